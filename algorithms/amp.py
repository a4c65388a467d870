"""Adversarial Motion Priors: a discriminator on (s, s') AMP features and the style reward it gives.

Shared by both learners (docs/architecture.md, "AMP component contract"): PPO adds :meth:`loss`
to its minibatch loss and optimises the discriminator in its own Adam; SAC couples it into the
actor's AdamW through :meth:`parameter_groups` (``amp.coupling=actor``) or gives it its own optimiser.
"""

from __future__ import annotations

from typing import Callable

import torch
from tensordict import TensorDict
from torch import nn

from ampbench.algorithms import amp_author as AA
from ampbench.algorithms.base import bf16_autocast
from ampbench.algorithms.config import AMPConfig
from ampbench.algorithms.networks import RunningNorm, build_mlp, mlp_with_input_grad

ExpertSampler = Callable[[int], tuple[torch.Tensor, torch.Tensor]]


class AMPComponent(nn.Module):
    """Discriminator D(s, s') with its own feature normaliser, least-squares loss and style reward."""

    def __init__(
        self,
        feature_dim: int,
        cfg: AMPConfig,
        expert_sampler: ExpertSampler,
        device: torch.device | str,
        blocks: dict[str, slice] | None = None,
    ) -> None:
        super().__init__()
        if not cfg.discriminator.hidden:
            raise ValueError("amp.discriminator.hidden needs at least one layer (trunk and head)")
        if cfg.precision not in ("default", "bf16"):
            raise ValueError(f"amp.precision must be default | bf16, got {cfg.precision!r}")
        if cfg.loss not in AA.LOSSES:
            raise ValueError(f"amp.loss must be lessa | escontrela | bce | lsgan, got {cfg.loss!r}")
        if cfg.penalty_on not in AA.PENALTY_ON or (cfg.penalty_on == "both" and cfg.loss == "escontrela"):
            raise ValueError(
                f"amp.penalty_on must be expert | both (both not with escontrela), got {cfg.penalty_on!r}"
            )
        if cfg.task_reward_transform not in AA.TASK_TRANSFORMS:
            raise ValueError(
                f"amp.task_reward_transform must be none | zscore_sigmoid, got {cfg.task_reward_transform!r}"
            )
        if not cfg.input_noise >= 0.0:
            raise ValueError(f"amp.input_noise must be >= 0 (a std in running stds), got {cfg.input_noise}")
        self.cfg, self.feature_dim = cfg, int(feature_dim)
        self.expert_sampler = expert_sampler
        self.device = torch.device(device)
        # named feature blocks (the env's AMP layout): each gets a logged expert-policy gap, which
        # tells which quantities the discriminator can separate on
        self.blocks = dict(blocks or {})
        self.gap_names = tuple(f"amp_gap_{name}" for name in self.blocks)
        # what a learner logs from each discriminator update's :meth:`loss`
        self.metric_names = ("loss_amp", "loss_grad", "d_expert", "d_policy") + self.gap_names
        if cfg.head_reg > 0:
            self.metric_names += ("loss_head",)
        # amp.task_reward_transform=zscore_sigmoid: running statistics of the task reward
        self.task_transform = AA.TaskRewardTransform() if cfg.task_reward_transform != "none" else None
        # one normaliser per state, shared by s and s' (the same quantities, one step apart)
        self.normalizer = RunningNorm(self.feature_dim, min_std=cfg.normalizer_min_std)
        mlp = build_mlp(2 * self.feature_dim, 1, cfg.discriminator)
        # the final linear map is the head (its own, larger weight decay, as in Escontrela et al.)
        self.trunk, self.head = mlp[:-1], mlp[-1]
        # the layers in order, unregistered (a plain list): the gradient penalty's written-out input
        # gradient walks them; without LayerNorm it needs no double backward, so it can be compiled
        self._layers = list(mlp)
        self._explicit_grad = not cfg.discriminator.layer_norm
        self._loss_terms_fn = self._loss_terms
        self.to(self.device)

    # --- discriminator -----------------------------------------------------------------------
    def _inputs(self, s: torch.Tensor, s_next: torch.Tensor) -> torch.Tensor:
        """Normalised discriminator input [norm(s), norm(s')]."""
        return torch.cat((self.normalizer(s), self.normalizer(s_next)), dim=-1)

    def _d(self, x: torch.Tensor) -> torch.Tensor:
        return self.head(self.trunk(x)).squeeze(-1)

    def discriminate(self, s: torch.Tensor, s_next: torch.Tensor) -> torch.Tensor:
        """D(s, s') per pair, ``[B]`` (the ``disc_output`` of eval and analysis)."""
        return self._d(self._inputs(s, s_next))

    @torch.no_grad()
    def style_score(self, s: torch.Tensor, s_next: torch.Tensor) -> torch.Tensor:
        """``max(0, 1 - 0.25 (D - 1)^2)`` in [0, 1]: 1 where D calls the pair expert (D = 1)."""
        d = self.discriminate(s, s_next)
        if self.cfg.loss == "bce":  # D is a logit: the author's -log(max(1 - sigmoid(D), 1e-4))
            return AA.bce_style_reward(d)
        return (1.0 - 0.25 * (d - 1.0).square()).clamp_min(0.0)

    @torch.no_grad()
    def style_reward(self, s: torch.Tensor, s_next: torch.Tensor) -> torch.Tensor:
        """``reward_coef * style_score``, ``[B]``."""
        return self.cfg.reward_coef * self.style_score(s, s_next)

    def mix(self, task: torch.Tensor, style: torch.Tensor) -> torch.Tensor:
        """The reward the learner optimises: ``style_weight * style + task_weight * task``."""
        if self.task_transform is not None:  # the task reward z-scored and squashed (amp_author.py)
            task = self.task_transform(task)
        return self.cfg.style_weight * style + self.cfg.task_weight * task

    # --- training ------------------------------------------------------------------------------
    def sample_expert(self, n: int) -> tuple[torch.Tensor, torch.Tensor]:
        """``n`` expert pairs (s, s') on this component's device."""
        s, s_next = self.expert_sampler(int(n))
        return s.to(self.device, torch.float32), s_next.to(self.device, torch.float32)

    def loss(
        self,
        s_policy: torch.Tensor,
        s_next_policy: torch.Tensor,
        expert: tuple[torch.Tensor, torch.Tensor] | None = None,
    ) -> TensorDict:
        """Least-squares loss (expert -> +1, policy -> -1) and the gradient penalty on expert pairs.

        As in the paper's discriminator objective: ``E_e[(D - 1)^2] + E_p[(D + 1)^2]`` and
        ``w_gp / 2 * E_e[||grad D||^2]``. The paper writes the penalty's gradient as ``grad_phi``
        (w.r.t. the discriminator's parameters); we read that as a typo and take it with respect
        to the discriminator's inputs, as AMP (Peng et al. 2021) does. The inputs are the
        normalised features, which is what the network sees. (Escontrela et al. weight the LSQ
        terms by 1/2 and the penalty by w_gp without the 1/2.) ``expert`` pairs may be passed in
        (as many as policy pairs); otherwise they are drawn from the expert sampler.
        ``amp.loss=escontrela`` gives Escontrela et al.'s form instead (see :meth:`_loss_terms`).
        """
        s_e, s_next_e = self.sample_expert(s_policy.shape[0]) if expert is None else expert
        z_e = self._inputs(s_e, s_next_e).detach()
        z_p = self._inputs(s_policy.detach(), s_next_policy.detach())
        # amp.loss=escontrela: the penalty on the expert pairs as sampled (their code's quirk: D
        # is evaluated there on raw features, which it never sees otherwise)
        x_gp = torch.cat((s_e, s_next_e), -1).detach() if self.cfg.loss == "escontrela" else None
        with bf16_autocast(self.device, self.cfg.precision == "bf16"):
            loss_amp, grad_penalty, d_e, d_p, grad_norm = self._loss_terms_fn(
                self._add_input_noise(z_e), self._add_input_noise(z_p), x_gp
            )
        out = TensorDict(
            loss_amp=loss_amp.float(),
            loss_grad=self.cfg.grad_penalty * grad_penalty.float(),
            grad_penalty=grad_penalty.float(),
            d_expert=d_e.float(),
            d_policy=d_p.float(),
            grad_norm_expert=grad_norm.float(),
            batch_size=[],
        )
        out.update(self.feature_gaps(z_p[:, : self.feature_dim], z_e[:, : self.feature_dim]))
        if self.cfg.head_reg > 0:  # the author's logit regularisation, added to the total as is
            out["loss_head"] = self.cfg.head_reg * AA.head_weight_sq(self.head)
        return out

    def _loss_terms(
        self, x_e: torch.Tensor, x_p: torch.Tensor, x_gp: torch.Tensor | None = None
    ) -> tuple[torch.Tensor, ...]:
        """LSQ loss, gradient penalty before its coefficient and the logged means.

        x_e, x_p: (noisy) normalised inputs; x_gp: the penalty's inputs when they differ from x_e
        (amp.loss=escontrela), which also switches to that loss's weights (1/2 on LSQ, none on GP).
        """
        if self.cfg.loss in ("bce", "lsgan") or self.cfg.penalty_on == "both":
            return self._author_loss_terms(x_e, x_p)
        if x_gp is None:
            d_e, grad = self._d_and_input_grad(x_e)
            lsq_w, gp_w = 1.0, 0.5
        else:
            d_e, (_, grad) = self._d(x_e), self._d_and_input_grad(x_gp)
            lsq_w, gp_w = 0.5, 1.0
        d_p = self._d(x_p)
        loss_amp = lsq_w * ((d_e.float() - 1.0).square().mean() + (d_p.float() + 1.0).square().mean())
        grad_penalty = gp_w * grad.float().square().sum(-1).mean()  # L_grad, before its coefficient
        return (
            loss_amp,
            grad_penalty,
            d_e.detach().float().mean(),
            d_p.detach().float().mean(),
            grad.detach().float().norm(dim=-1).mean(),
        )

    def _author_loss_terms(self, x_e: torch.Tensor, x_p: torch.Tensor) -> tuple[torch.Tensor, ...]:
        """:meth:`_loss_terms` for amp.loss=bce|lsgan or amp.penalty_on=both (algorithms/amp_author.py)."""
        d_e, grad_e = self._d_and_input_grad(x_e)
        d_p, grad_p = self._d_and_input_grad(x_p) if self.cfg.penalty_on == "both" else (self._d(x_p), None)
        if self.cfg.loss == "lessa":  # the paper's weights: 1 on LSQ, 1/2 on the penalty
            loss_amp = (d_e.float() - 1.0).square().mean() + (d_p.float() + 1.0).square().mean()
            gp = 0.5 * AA.penalty(grad_e, grad_p)
        else:
            loss_amp, gp = AA.classifier_loss(self.cfg.loss, d_e, d_p), AA.penalty(grad_e, grad_p)
        return (
            loss_amp,
            gp,
            d_e.detach().float().mean(),
            d_p.detach().float().mean(),
            grad_e.detach().float().norm(dim=-1).mean(),
        )

    def _d_and_input_grad(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """D(x) and dD/dx: written out through the layers, or by autograd (with LayerNorm)."""
        if self._explicit_grad:
            return mlp_with_input_grad(self._layers, x)
        x = x.detach().requires_grad_(True)
        d = self._d(x)
        (grad,) = torch.autograd.grad(d.sum(), x, create_graph=True)
        return d, grad

    def compile_loss(self, backend: str = "inductor", mode: str | None = None) -> None:
        """``torch.compile`` the discriminator's loss terms (fused elementwise work; no double backward)."""
        if not self._explicit_grad:
            raise ValueError(
                "compiling the AMP loss needs amp.discriminator.layer_norm=false "
                "(its gradient penalty would need double backward, which torch.compile lacks)"
            )
        self._loss_terms_fn = torch.compile(self._loss_terms, backend=backend, mode=mode)

    def _add_input_noise(self, z: torch.Tensor) -> torch.Tensor:
        """``z`` plus N(0, input_noise^2) per element (the loss's instance noise); ``z`` when it is 0."""
        if self.cfg.input_noise <= 0.0:
            return z
        return z + self.cfg.input_noise * torch.randn_like(z)

    def feature_gaps(self, z_policy: torch.Tensor, z_expert: torch.Tensor) -> dict[str, torch.Tensor]:
        """Per block, the mean over its features of |mean_policy - mean_expert| of normalised s (in
        running stds): large where the discriminator has an easy cue."""
        diff = (z_policy.mean(0) - z_expert.mean(0)).abs()
        return {name: diff[sl].mean() for name, sl in zip(self.gap_names, self.blocks.values())}

    @torch.no_grad()
    def update_normalizer(self, features: torch.Tensor) -> None:
        """Merge single-state features ``[..., F]`` (policy and/or expert) into the normaliser."""
        self.normalizer.update(features.to(self.device))

    @torch.no_grad()
    def observe_policy(self, s_policy: torch.Tensor) -> None:
        """Merge policy states ``[B, F]`` and as many expert states into the normaliser.

        Both sources shape the statistics (as in Escontrela et al.): fitted to policy states
        alone, the units of the expert's inputs follow whatever the policy does, and the
        discriminator may then rank off-distribution pairs above near-expert ones (a probe on
        the Go2 rated standing still above tracking the reference clip that way; docs/results.md).
        """
        s_e, _ = self.sample_expert(s_policy.shape[0])
        self.update_normalizer(torch.cat((s_policy.to(self.device, torch.float32), s_e), 0))

    def parameter_groups(self) -> list[dict]:
        """Optimiser groups: trunk and head, each with its weight decay (no lr: the caller's)."""
        return [
            {
                "params": list(self.trunk.parameters()),
                "weight_decay": self.cfg.weight_decay_trunk,
                "name": "disc_trunk",
            },
            {
                "params": list(self.head.parameters()),
                "weight_decay": self.cfg.weight_decay_head,
                "name": "disc_head",
            },
        ]

"""PPO (rsl_rl / Escontrela et al. 2022 flavour) on TorchRL's ClipPPOLoss and GAE, with optional AMP.

One :meth:`PPOLearner.iterate` = ``num_steps`` vectorised env steps into a preallocated device
tensordict ``[num_envs, num_steps]``, GAE once over the rollout, then ``epochs x minibatches``
Adam steps with a KL-adaptive learning rate. With AMP the rollout's task reward is replaced by
``mix(task, style)`` before GAE, the rollout's AMP pairs go to a policy-transition buffer, and
the discriminator's loss joins the first ``amp.updates_per_iteration`` (at most epochs x minibatches)
minibatch losses (same Adam).
No host-device sync in :meth:`iterate`: counters are Python ints, everything else stays on device.
"""

from __future__ import annotations

import math
from typing import Any

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModule, TensorDictSequential
from torch import nn
from torchrl.envs import EnvBase
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.modules import IndependentNormal, ProbabilisticActor, ValueOperator
from torchrl.objectives import ClipPPOLoss

from ampbench.algorithms.amp import AMPComponent
from ampbench.algorithms.base import (
    Learner,
    UpdateGraphs,
    action_bounds,
    apply_matmul_precision,
    check_parts,
    compiled_losses,
    record_env_signals,
)
from ampbench.algorithms.config import PPOConfig, ReplayConfig
from ampbench.algorithms.networks import (
    NORM_OBS_KEY,
    GaussianActorNet,
    action_std_floor,
    build_mlp,
    load_widened,
    make_obs_norm,
    norm_module,
)
from ampbench.algorithms.ppo_rollout import (
    LOG_PROB,
    LOSS_KEYS,
    RAW_ACTION,
    allocate_rollout,
    make_gae,
    normalised_advantages,
    rollout_keys,
)
from ampbench.algorithms.replay import Replay
from ampbench.core.plugins import register_learner

_MIN_LR, _MAX_LR = 1e-5, 1e-2  # rsl_rl's bounds of the adaptive learning rate
_PPO_METRICS = ("loss_objective", "loss_critic", "loss_entropy", "entropy", "kl", "lr")
_HALF_LOG_2PI_E = 0.5 * math.log(2 * math.pi * math.e)  # entropy of N(0, 1) per dimension


def gaussian_kl(
    loc_old: torch.Tensor, scale_old: torch.Tensor, loc: torch.Tensor, scale: torch.Tensor
) -> torch.Tensor:
    """KL(old || new) of diagonal Gaussians, summed over the action dimension."""
    return (
        torch.log(scale / scale_old)
        + (scale_old.square() + (loc_old - loc).square()) / (2.0 * scale.square())
        - 0.5
    ).sum(-1)


def adapt_lr(lr: torch.Tensor, kl: torch.Tensor, target_kl: float) -> torch.Tensor:
    """rsl_rl's rule: /1.5 when KL > 2 target, x1.5 when 0 < KL < target / 2 (on device, no sync)."""
    down = (lr / 1.5).clamp_min(_MIN_LR)
    up = (lr * 1.5).clamp_max(_MAX_LR)
    return torch.where(kl > 2.0 * target_kl, down, torch.where((kl < 0.5 * target_kl) & (kl > 0.0), up, lr))


class _Clamp(nn.Module):
    """Clamps the raw Gaussian sample into the action spec's box (the env never sees more)."""

    def __init__(self, low: torch.Tensor, high: torch.Tensor) -> None:
        super().__init__()
        self.register_buffer("low", low)
        self.register_buffer("high", high)

    def forward(self, a: torch.Tensor) -> torch.Tensor:
        return torch.maximum(torch.minimum(a, self.high), self.low)


class PPOLearner(Learner):
    """Clipped PPO with GAE, KL-adaptive learning rate and optional AMP style reward."""

    def __init__(self, env: EnvBase, cfg: PPOConfig, amp: AMPComponent | None = None, seed: int = 0) -> None:
        apply_matmul_precision(cfg.matmul_precision, allowed=("highest", "high"))
        self._init_state(env, cfg, amp, seed)
        self.iteration = 0  # iterate() calls; self.updates counts minibatch gradient steps
        obs_dim = int(env.observation_spec["observation"].shape[-1])
        act_dim = int(env.action_spec.shape[-1])
        self._build_networks(obs_dim, act_dim)
        self._build_optimiser()
        self.gae = make_gae(cfg, self.critic)
        self._amp_buffer = self._make_amp_buffer() if amp is not None else None
        self._ppo_terms_fn = compiled_losses(self._ppo_terms, cfg, amp)
        self._graphs = UpdateGraphs(self._gradient_step, self._use_graph, ("minibatch", "minibatch_with_amp"))
        self._rollout: TensorDictBase | None = None
        self._td: TensorDictBase | None = None

    # --- construction --------------------------------------------------------------------------
    def _build_networks(self, obs_dim: int, act_dim: int) -> None:
        cfg = self.cfg
        self.obs_norm = make_obs_norm(obs_dim, cfg.obs_norm).to(self.device)
        floor = action_std_floor(self.env, cfg.min_std, act_dim)
        # state-independent log-std (rsl_rl); no upper bound, the floor is the contract with the env
        self.actor_net = GaussianActorNet(
            obs_dim,
            act_dim,
            cfg.actor,
            floor,
            max_std=float("inf"),
            state_dependent=False,
            init_std=cfg.init_std,
        ).to(self.device)
        body = TensorDictSequential(
            norm_module(self.obs_norm),
            TensorDictModule(self.actor_net, in_keys=[NORM_OBS_KEY], out_keys=["loc", "scale"]),
        )
        self.actor = ProbabilisticActor(
            body,
            in_keys=["loc", "scale"],
            out_keys=[RAW_ACTION],
            distribution_class=IndependentNormal,
            return_log_prob=True,
            log_prob_key=LOG_PROB,
        )
        self.critic_net = build_mlp(obs_dim, 1, cfg.critic).to(self.device)
        self.critic = TensorDictSequential(
            norm_module(self.obs_norm), ValueOperator(self.critic_net, in_keys=[NORM_OBS_KEY])
        )
        low, high = action_bounds(self.env, self.device)
        self.clamp = TensorDictModule(_Clamp(low, high), in_keys=[RAW_ACTION], out_keys=["action"])
        self._policy = TensorDictSequential(self.actor, self.clamp)
        self.loss_module = ClipPPOLoss(
            self.actor,
            self.critic,
            clip_epsilon=cfg.clip,
            entropy_bonus=False,  # entropy: _gradient_step
            critic_coeff=cfg.value_coef,
            loss_critic_type="l2",
            normalize_advantage=False,
            clip_value=cfg.clip,
            functional=False,
        )
        self.loss_module.set_keys(action=RAW_ACTION, sample_log_prob=LOG_PROB)
        # TorchRL (0.13-0.14) keeps clip_value as a buffer on the networks' device and branches on it
        # in Python (`if self.clip_value:`), a host sync in every minibatch that also breaks CUDA graph
        # capture. A constant of the run: kept as a Python float (the clamp takes a number; a CPU
        # tensor would not do, measured: clamp wants its bounds on the input's device).
        clip = getattr(self.loss_module, "clip_value", None)
        if isinstance(clip, torch.Tensor):
            delattr(self.loss_module, "clip_value")  # drop the buffer, then a plain attribute
            self.loss_module.clip_value = float(clip)
        if cfg.freeze_actor:  # a control run: no gradient reaches the actor, so Adam never moves it
            self.actor_net.requires_grad_(False)
        self._ac_params = [
            p for p in [*self.actor_net.parameters(), *self.critic_net.parameters()] if p.requires_grad
        ]

    def _build_optimiser(self) -> None:
        # one lr tensor shared by every group: the KL rule rescales the discriminator's lr too, as in
        # Escontrela et al.; a tensor lr lets the rule act without leaving the device
        self.lr = torch.tensor(float(self.cfg.lr), device=self.device)
        groups = [{"params": self._ac_params, "weight_decay": 0.0, "name": "actor_critic"}]
        if self.amp is not None:
            groups += self.amp.parameter_groups()
        for g in groups:
            g["lr"] = self.lr
        # fused Adam reads a CUDA lr tensor without a sync; the CPU path reads it directly;
        # capturable: step counters on the device, so the step replays inside the update's graph
        self.optim = torch.optim.Adam(
            groups, lr=self.lr, fused=self.device.type == "cuda", capturable=self._use_graph
        )

    def _make_amp_buffer(self) -> Replay:
        """Policy (s, s') pairs for the discriminator: a uniform device ring buffer (the SAC replay's
        class, so an iteration's batches are drawn in one call and sliced)."""
        return Replay(
            ReplayConfig(capacity=int(self.amp.cfg.policy_buffer_size)), self._amp_batch_size(), self.device
        )

    def _amp_batch_size(self) -> int:
        """``amp.batch_size``; 0 means the PPO minibatch size (Escontrela et al.)."""
        bs = int(self.amp.cfg.batch_size)
        return bs if bs > 0 else max(1, self.num_envs * self.cfg.num_steps // self.cfg.minibatches)

    # --- Learner contract ------------------------------------------------------------------------
    @property
    def steps_per_iteration(self) -> int:
        return int(self.cfg.num_steps)

    def policy(self) -> TensorDictModule:
        return self._policy

    def iterate(self) -> None:
        self.learn(self.collect())

    def learn(self, rollout: TensorDictBase) -> None:
        """Everything after collection: rewards, GAE, minibatch updates, normalisers, counters."""
        self._log_rollout(rollout)
        if self.amp is not None:
            self._apply_style_reward(rollout)
        normalised_advantages(self.gae, rollout)
        self._update(rollout.select(*LOSS_KEYS).reshape(-1))
        if not self.cfg.freeze_actor:  # a frozen policy keeps its input normalisation too
            self.obs_norm.update(rollout.get("observation"))
        if self.amp is not None:
            self.amp.observe_policy(rollout.get("amp_obs").flatten(0, 1))
        self.step += self.steps_per_iteration
        self.iteration += 1

    # --- collection ----------------------------------------------------------------------------
    @torch.no_grad()
    def collect(self) -> TensorDictBase:
        """``num_steps`` vectorised env steps into the preallocated rollout (returned, reused next time)."""
        td = self._td if self._td is not None else self.env.reset()
        with set_exploration_type(ExplorationType.RANDOM):
            for t in range(self.cfg.num_steps):
                self._policy(td)
                td, next_td = self.env.step_and_maybe_reset(td)
                self._store(t, td)
                td = next_td
        self._td = td
        return self._rollout

    def _store(self, t: int, td: TensorDictBase) -> None:
        """Write step ``t`` into the rollout (allocated on the first step, reused afterwards)."""
        if self._rollout is None:
            self._keys = rollout_keys(td, with_amp=self.amp is not None)
            self._rollout = allocate_rollout(td, self._keys, self.cfg.num_steps)
        self._rollout[:, t] = td.select(*self._keys)

    def _log_rollout(self, ro: TensorDictBase) -> None:
        """Per-iteration means of the rollout's env signals (tensors, reduced at log time)."""
        nxt = ro.get("next")
        self.metrics.add("task_reward", nxt.get("reward").mean())
        if self.amp is None:  # with AMP, "reward" is the mixed reward (_apply_style_reward)
            self.metrics.add("reward", nxt.get("reward").mean())
        record_env_signals(self.metrics, nxt)

    # --- AMP -----------------------------------------------------------------------------------
    def _apply_style_reward(self, ro: TensorDictBase) -> None:
        """Replace the task reward by mix(task, style) and push the AMP pairs to the buffer."""
        s, s_next = ro.get("amp_obs"), ro.get(("next", "amp_obs"))
        score = self.amp.style_score(s.flatten(0, 1), s_next.flatten(0, 1)).reshape(s.shape[:2] + (1,))
        style = self.amp.cfg.reward_coef * score
        task = ro.get(("next", "reward"))
        reward = self.amp.mix(task, style)
        ro.set(("next", "reward"), reward)
        self.metrics.add("style_score", score.mean())
        self.metrics.add("disc_reward", style.mean())
        self.metrics.add("reward", reward.mean())
        self._amp_buffer.extend(
            TensorDict(
                s=s.flatten(0, 1),
                s_next=s_next.flatten(0, 1),
                batch_size=[s.shape[0] * s.shape[1]],
                device=self.device,
            )
        )

    # --- update --------------------------------------------------------------------------------
    def _update(self, flat: TensorDictBase) -> None:
        cfg = self.cfg
        n = flat.shape[0]
        mb = n // cfg.minibatches
        amp_updates = (
            0
            if self.amp is None
            else min(int(self.amp.cfg.updates_per_iteration), cfg.epochs * cfg.minibatches)
        )
        amp_batches = self._amp_batches(amp_updates)
        u = 0
        for _ in range(cfg.epochs):
            # one gather per epoch; the minibatches are views of the shuffled rollout
            shuffled = flat[torch.randperm(n, device=self.device)]
            for i in range(cfg.minibatches):
                amp_batch = amp_batches[u] if u < amp_updates else None
                self._minibatch_step(shuffled[i * mb : (i + 1) * mb], amp_batch)
                u += 1
        self.updates += u

    def _amp_batches(self, k: int) -> list[TensorDictBase]:
        """The iteration's ``k`` discriminator batches of policy and expert pairs, drawn in one call each.

        Both draws are uniform with replacement, so one draw of ``k x batch`` has the law of ``k``
        draws; TorchRL's per-call sampling overhead (a few hundred microseconds of Python) is paid once.
        """
        if k <= 0:
            return []
        bs = self._amp_buffer.batch_size
        policy = list(self._amp_buffer.sample_batches(k))
        s_e, s_next_e = self.amp.sample_expert(k * bs)
        return [
            TensorDict(
                s=pol.get("s"),
                s_next=pol.get("s_next"),
                s_e=s_e[i * bs : (i + 1) * bs],
                s_next_e=s_next_e[i * bs : (i + 1) * bs],
                batch_size=[bs],
            )
            for i, pol in enumerate(policy)
        ]

    def _minibatch_step(self, batch: TensorDictBase, amp_batch: TensorDictBase | None) -> None:
        """One minibatch update (with the discriminator when ``amp_batch`` is given), replayed as a graph."""
        with_amp = amp_batch is not None
        inputs = TensorDict(batch=batch, batch_size=[])
        if with_amp:
            inputs["amp"] = amp_batch
        out = self._graphs[with_amp](inputs)
        self.metrics.add_outputs(out, _PPO_METRICS + (self.amp.metric_names if with_amp else ()))

    def _ppo_terms(self, batch: TensorDictBase) -> dict[str, torch.Tensor]:
        """Clipped surrogate, value loss, entropy bonus and KL to the rollout's policy (the compiled part)."""
        out = self.loss_module(batch)
        loc, scale = self.actor_net(self.obs_norm(batch.get("observation")))
        # entropy of the new Gaussian, here rather than ClipPPOLoss's (TorchRL 0.14 checks it for
        # inf on the host each call: a sync that also breaks graph capture)
        entropy = (_HALF_LOG_2PI_E + scale.log()).sum(-1).mean()
        kl = gaussian_kl(batch.get("loc"), batch.get("scale"), loc.detach(), scale.detach()).mean()
        return {
            "loss_objective": out["loss_objective"],
            "loss_critic": out["loss_critic"],
            "loss_entropy": -self.cfg.entropy_coef * entropy,
            "entropy": entropy,
            "kl": kl,
        }

    def _gradient_step(self, inputs: TensorDictBase, with_amp: bool) -> dict[str, torch.Tensor]:
        """PPO (+ discriminator) loss, backward, clipping, Adam step and the KL rule, on the device."""
        cfg = self.cfg
        metrics = dict(self._ppo_terms_fn(inputs["batch"]))
        loss = metrics["loss_objective"] + metrics["loss_critic"] + metrics["loss_entropy"]
        if cfg.adaptive_lr:
            with torch.no_grad():
                self.lr.copy_(adapt_lr(self.lr, metrics["kl"], cfg.target_kl))
        if with_amp:
            amp_in = inputs["amp"]
            amp_out = self.amp.loss(amp_in["s"], amp_in["s_next"], expert=(amp_in["s_e"], amp_in["s_next_e"]))
            loss = loss + amp_out["loss_amp"] + amp_out["loss_grad"]
            if "loss_head" in amp_out.keys():  # amp.head_reg (algorithms/amp_author.py)
                loss = loss + amp_out["loss_head"]
            metrics.update({k: amp_out[k] for k in self.amp.metric_names})
        self.optim.zero_grad(set_to_none=True)
        loss.backward()
        # the discriminator is left out of the clip, as in Escontrela et al.
        nn.utils.clip_grad_norm_(self._ac_params, cfg.max_grad_norm)
        self.optim.step()
        metrics["lr"] = self.lr
        return metrics

    # --- checkpoints ---------------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        state = {
            "actor": self.actor.state_dict(),
            "critic": self.critic.state_dict(),
            "optim": self.optim.state_dict(),
            "lr": self.lr.detach().cpu(),
            "step": self.step,
            "iteration": self.iteration,
            "updates": self.updates,
        }
        if self.amp is not None:
            # the policy-transition buffer is not saved: it refills from the next rollouts
            state["amp"] = self.amp.state_dict()
        return state

    def load_state_dict(self, state: dict[str, Any], parts: str = "all") -> None:
        check_parts(parts)
        load_widened(self.actor, state["actor"])
        if parts == "actor":
            return
        self.critic.load_state_dict(state["critic"])
        self.optim.load_state_dict(state["optim"])
        self.lr.copy_(torch.as_tensor(state["lr"]))
        for g in self.optim.param_groups:  # loading copies the lr per group: share it again
            g["lr"] = self.lr
        if self.amp is not None and "amp" in state:
            self.amp.load_state_dict(state["amp"])
        self.step, self.iteration = int(state["step"]), int(state["iteration"])
        self.updates = int(state.get("updates", 0))
        self._td = None


# registered on import, as a plugin's learner is (docs/extending.md): the factory is the class itself
register_learner(PPOConfig, PPOLearner)

"""The AMP options of the paper author's public learner, usable with any preset.

``amp.loss=bce|lsgan`` (discriminator losses), ``amp.penalty_on=both`` (gradient penalty on expert
and policy pairs, averaged), ``amp.head_reg`` (squared head weights), the BCE style reward
-log(max(1 - sigmoid(D), 1e-4)), and ``amp.task_reward_transform=zscore_sigmoid`` (the task
reward z-scored by running statistics, clipped to +/-5, then squashed by a sigmoid). The
coefficients that weigh these terms are ampbench's existing keys (docs/reproducing.md,
"preset=author_code").
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

LOSSES = ("lessa", "escontrela", "bce", "lsgan")
PENALTY_ON = ("expert", "both")
TASK_TRANSFORMS = ("none", "zscore_sigmoid")
BCE_REWARD_FLOOR = 1e-4  # the author's floor inside the log of the BCE style reward
ZSCORE_CLIP = 5.0
ZSCORE_EPS = 1e-4  # added to the running variance before the square root


def classifier_loss(kind: str, d_e: torch.Tensor, d_p: torch.Tensor) -> torch.Tensor:
    """bce: 0.5 (BCE(D_e, 1) + BCE(D_p, 0)) on logits; lsgan: 0.5 (E(D_e - 1)^2 + E(D_p + 1)^2)."""
    d_e, d_p = d_e.float(), d_p.float()
    if kind == "bce":
        return 0.5 * (
            F.binary_cross_entropy_with_logits(d_e, torch.ones_like(d_e))
            + F.binary_cross_entropy_with_logits(d_p, torch.zeros_like(d_p))
        )
    return 0.5 * ((d_e - 1.0).square().mean() + (d_p + 1.0).square().mean())


def penalty(grad_e: torch.Tensor, grad_p: torch.Tensor | None) -> torch.Tensor:
    """E||grad D_e||^2, or with policy gradients 0.5 (E||grad D_e||^2 + E||grad D_p||^2)."""
    pe = grad_e.float().square().sum(-1).mean()
    if grad_p is None:
        return pe
    return 0.5 * (pe + grad_p.float().square().sum(-1).mean())


def head_weight_sq(head: nn.Linear) -> torch.Tensor:
    """Sum of the squared head weights (bias excluded), the author's logit regularisation."""
    return head.weight.square().sum()


def bce_style_reward(d: torch.Tensor) -> torch.Tensor:
    """-log(max(1 - sigmoid(D), 1e-4)) per pair."""
    return -torch.log((1.0 - torch.sigmoid(d)).clamp_min(BCE_REWARD_FLOOR))


def lsq_style_score(d: torch.Tensor) -> torch.Tensor:
    """max(0, 1 - 0.25 (D - 1)^2) per pair (the least-squares losses' style score)."""
    return (1.0 - 0.25 * (d - 1.0).square()).clamp_min(0.0)


class TaskRewardTransform(nn.Module):
    """sigmoid(clip((r - mean) / sqrt(var + 1e-4), -5, 5)), mean and var running over every batch seen.

    The statistics are merged with each batch before it is normalised (the author's order); all
    state is preallocated buffers updated in place (no host sync).
    """

    def __init__(self) -> None:
        super().__init__()
        self.register_buffer("count", torch.zeros((), dtype=torch.float64))
        self.register_buffer("mean", torch.zeros((), dtype=torch.float64))
        self.register_buffer("var", torch.ones((), dtype=torch.float64))

    @torch.no_grad()
    def update(self, r: torch.Tensor) -> None:
        """Merge a batch into the running mean and variance (parallel-variance formula)."""
        x = r.detach().double().reshape(-1)
        n = float(x.numel())
        b_mean, b_var = x.mean(), x.var(unbiased=False)
        total = self.count + n
        delta = b_mean - self.mean
        m2 = self.var * self.count + b_var * n + delta.square() * self.count * n / total
        self.mean.add_(delta * n / total)
        self.var.copy_(m2 / total)
        self.count.copy_(total)

    def forward(self, r: torch.Tensor, update: bool = True) -> torch.Tensor:
        if update:
            self.update(r)
        z = (r.double() - self.mean) / torch.sqrt(self.var + ZSCORE_EPS)
        return torch.sigmoid(z.clamp(-ZSCORE_CLIP, ZSCORE_CLIP)).to(r.dtype)

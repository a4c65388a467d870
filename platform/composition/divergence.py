"""How a training run notices it diverged: NaN or inf in a logged loss, or in the learner's state
when a checkpoint is written (then the run stops as `diverged`, saying where)."""

from __future__ import annotations

import math
from typing import Any

import torch


def non_finite_losses(metrics: dict[str, float]) -> dict[str, float]:
    """The ``loss*`` entries of a metrics row that are NaN or inf (a diverged learner)."""
    return {k: v for k, v in metrics.items() if k.startswith("loss") and not math.isfinite(v)}


def non_finite_entry(state: dict[str, Any], skip: tuple[str, ...] = ("replay",)) -> str | None:
    """The first floating tensor of a learner state dict holding NaN or inf (dotted key), or None.

    The replay buffer is left out (its size; its observations come from the env, whose exploded
    worlds are counted by bad_worlds). One host sync per device, at checkpoint time only.
    """
    tensors = [(k, t) for k, t in _tensors(state, "", skip) if t.is_floating_point() and t.numel()]
    by_device: dict[torch.device, list[torch.Tensor]] = {}
    for _, t in tensors:
        by_device.setdefault(t.device, []).append(torch.isfinite(t).all())
    if all(bool(torch.stack(flags).all()) for flags in by_device.values()):
        return None
    return next(k for k, t in tensors if not bool(torch.isfinite(t).all()))


def _tensors(tree: Any, prefix: str, skip: tuple[str, ...]):
    if isinstance(tree, dict):
        for k, v in tree.items():
            if k not in skip:
                yield from _tensors(v, f"{prefix}{k}.", skip)
    elif isinstance(tree, torch.Tensor):
        yield prefix[:-1], tree

"""The contract between the platform's training driver and a learner (SAC, PPO, ...).

The platform builds a learner from config (``platform/composition/builders.py``) and drives it:

    while learner.step * num_envs < total_env_steps:
        learner.iterate()                 # collect + update, no host-device sync
        if it is time to log: row = learner.metrics.pop()   # the one sync per log
        if it is time to checkpoint: save(learner.state_dict())

A learner owns its env, networks, optimisers, replay and counters. ``step`` counts vectorised
env steps (one step = ``num_envs`` transitions), the unit of every metrics row.
"""

from __future__ import annotations

import abc
import contextlib
from typing import Any, Callable, Iterable, Mapping

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModule
from torchrl.envs import EnvBase

from ampbench.algorithms.graphed import GraphedUpdate, captured_of


def apply_matmul_precision(precision: str, allowed: tuple[str, ...] = ("highest", "high", "bf16")) -> None:
    """Set this process's float32 matmul mode: TF32 for ``high``, full float32 otherwise.

    ``bf16`` (autocast) is applied by the learner around its losses; its matmuls outside autocast
    stay full float32. The flags are process-wide, so they are set both ways (a learner built
    with ``highest`` after one with ``high`` must not inherit TF32).
    """
    if precision not in allowed:
        raise ValueError(f"matmul_precision must be {' | '.join(allowed)}, got {precision!r}")
    tf32 = precision == "high"
    torch.backends.cuda.matmul.allow_tf32 = tf32
    torch.backends.cudnn.allow_tf32 = tf32


def bf16_autocast(device: torch.device, enabled: bool) -> contextlib.AbstractContextManager:
    """bf16 autocast on ``device`` if ``enabled`` (learners' and discriminator's ``bf16``), else nothing."""
    return torch.autocast(device.type, dtype=torch.bfloat16) if enabled else contextlib.nullcontext()


class MetricAccumulator:
    """Sums metric tensors on the device and reduces them only when logged.

    ``add(name, value)`` adds a mean-metric sample (a 0-d tensor or float); ``add_weighted(name,
    total, count)`` accumulates ``total / count`` statistics such as episode returns, where an
    iteration may finish no episode. ``pop()`` does a single device-to-host transfer.
    """

    def __init__(self) -> None:
        self._sums: dict[str, torch.Tensor] = {}
        self._counts: dict[str, torch.Tensor | float] = {}
        self.last_counts: dict[str, float] = {}  # sample counts behind the last pop's means

    def add(self, name: str, value: torch.Tensor | float) -> None:
        self.add_weighted(name, value, 1.0)

    def add_weighted(self, name: str, total: torch.Tensor | float, count: torch.Tensor | float) -> None:
        if isinstance(total, torch.Tensor):
            total = total.detach().float()
        if isinstance(count, torch.Tensor):
            count = count.detach().float()
        if name in self._sums:
            self._sums[name] = self._sums[name] + total
            self._counts[name] = self._counts[name] + count
        else:
            self._sums[name] = total if isinstance(total, torch.Tensor) else torch.tensor(float(total))
            self._counts[name] = count

    def add_dict(self, values: dict[str, torch.Tensor]) -> None:
        for k, v in values.items():
            self.add(k, v)

    def add_outputs(self, out: Mapping[str, torch.Tensor], names: Iterable[str]) -> None:
        """``add(k, out[k])`` for each of ``names``, through one stacked copy: a graphed update's
        outputs are overwritten by its next replay, and one stack is one kernel, not one per name."""
        names = tuple(names)
        values = torch.stack([out[k].detach().float().reshape(()) for k in names])
        for i, k in enumerate(names):
            self.add(k, values[i])

    def pop(self) -> dict[str, float]:
        """Means since the last pop; a weighted metric with zero count is omitted."""
        if not self._sums:
            return {}
        names = list(self._sums)
        device = next(iter(self._sums.values())).device
        sums = torch.stack([self._sums[n].to(device).float().reshape(()) for n in names])
        counts = torch.stack(
            [torch.as_tensor(self._counts[n], dtype=torch.float32, device=device).reshape(()) for n in names]
        )
        packed = torch.stack((sums, counts)).cpu().tolist()  # the single sync
        self._sums.clear()
        self._counts.clear()
        self.last_counts = dict(zip(names, packed[1]))
        return {n: s / c for n, s, c in zip(names, packed[0], packed[1]) if c > 0}


def action_bounds(env: EnvBase, device: torch.device) -> tuple[torch.Tensor, torch.Tensor]:
    """Per-dimension float32 low and high of the env's action spec on ``device`` (infinite when the
    spec has no box)."""
    act_dim = env.action_spec.shape[-1]
    space = getattr(env.action_spec, "space", None)
    if space is None or not hasattr(space, "low"):
        inf = torch.full((act_dim,), float("inf"), device=device)
        return -inf, inf
    low = torch.as_tensor(space.low, dtype=torch.float32).reshape(-1, act_dim)[0]
    high = torch.as_tensor(space.high, dtype=torch.float32).reshape(-1, act_dim)[0]
    return low.to(device), high.to(device)


def record_env_signals(metrics: MetricAccumulator, nxt: TensorDictBase) -> None:
    """The env's signals in ``nxt`` (the ``"next"`` of a step or of a rollout), where it emits them:
    mean return and length of the episodes that ended, each reward term's mean (``rew_<term>``) and
    the tracking ratio. The learner records ``task_reward`` and ``reward`` itself."""
    done = nxt.get("done").reshape(-1).float()
    n_done = done.sum()
    keys = nxt.keys()
    if "episode_reward" in keys:
        metrics.add_weighted("episode_return", (nxt.get("episode_reward").reshape(-1) * done).sum(), n_done)
    if "step_count" in keys:
        length = nxt.get("step_count").reshape(-1).float()
        metrics.add_weighted("episode_length", (length * done).sum(), n_done)
    if "reward_terms" in keys:
        for name, value in nxt.get("reward_terms").items():
            metrics.add(f"rew_{name}", value.mean())
    if "tracking_ratio" in keys:
        metrics.add("tracking_ratio", nxt.get("tracking_ratio").mean())


def check_parts(parts: str) -> None:
    """Refuse a ``parts`` that :meth:`Learner.load_state_dict` does not know."""
    if parts not in ("all", "actor"):
        raise ValueError(f"parts must be 'all' or 'actor', got {parts!r}")


def compiled_losses(fn: Callable, cfg: Any, amp: Any = None) -> Callable:
    """``fn`` under ``torch.compile`` (``cfg.compile_backend``, ``cfg.compile_mode``) when
    ``cfg.compile``, and the discriminator's loss with it; ``fn`` itself otherwise. Only the losses:
    backward, clipping and the optimiser steps run as they are (inside the update's CUDA graph)."""
    if not cfg.compile:
        return fn
    compiled = torch.compile(fn, backend=cfg.compile_backend, mode=cfg.compile_mode)
    if amp is not None:
        amp.compile_loss(cfg.compile_backend, cfg.compile_mode)
    return compiled


class UpdateGraphs(dict):
    """``{False: update, True: update with the discriminator}``, each a :class:`GraphedUpdate` of
    ``fn(inputs, with_discriminator)``: one graph per kind, since the discriminator's loss and
    penalty are extra kernels. ``names`` are the two names :meth:`Learner.cuda_graphs` reports."""

    def __init__(
        self, fn: Callable[[TensorDictBase, bool], dict], enabled: bool, names: tuple[str, str]
    ) -> None:
        super().__init__((flag, GraphedUpdate(lambda b, f=flag: fn(b, f), enabled)) for flag in (False, True))
        self.enabled, self.names = enabled, dict(zip((False, True), names))

    def report(self) -> dict[str, bool]:
        """``{name: captured}`` for the graphs used; ``{}`` when updates are not graphed."""
        if not self.enabled:
            return {}
        return captured_of({self.names[flag]: g for flag, g in self.items()})


class Learner(abc.ABC):
    """One algorithm's whole training state, driven by ``ampbench``'s trainer."""

    env: EnvBase
    step: int = 0  # vectorised env steps done so far
    metrics: MetricAccumulator
    _graphs: UpdateGraphs | None = None  # set by a learner whose updates replay as CUDA graphs

    def _init_state(self, env: EnvBase, cfg: Any, amp: Any, seed: int) -> None:
        """What every built-in learner starts from: the seed, its env, config and AMP component,
        the device, an empty accumulator, zero counters, and whether updates replay as CUDA graphs
        (``cfg.cuda_graph`` on a CUDA device)."""
        torch.manual_seed(int(seed))
        self.env, self.cfg, self.amp = env, cfg, amp
        self.device = env.device if env.device is not None else torch.device("cpu")
        self.metrics, self.step, self.updates = MetricAccumulator(), 0, 0
        self._use_graph = bool(cfg.cuda_graph) and self.device.type == "cuda"

    @property
    def num_envs(self) -> int:
        return int(self.env.batch_size.numel())

    def cuda_graphs(self) -> dict[str, bool]:
        """Name -> captured, for each update replayed as a CUDA graph (empty when none is used)."""
        return {} if self._graphs is None else self._graphs.report()

    @property
    @abc.abstractmethod
    def steps_per_iteration(self) -> int:
        """Vectorised env steps collected by one :meth:`iterate`."""

    @abc.abstractmethod
    def iterate(self) -> None:
        """Collect ``steps_per_iteration`` vectorised steps and update; record metrics in
        ``self.metrics`` (tensors, no host sync); advance ``self.step``."""

    @abc.abstractmethod
    def policy(self) -> TensorDictModule:
        """The actor for evaluation: reads ``"observation"`` writes ``"action"``; it is run
        under ``set_exploration_type(ExplorationType.DETERMINISTIC)`` for deterministic eval."""

    @abc.abstractmethod
    def state_dict(self) -> dict[str, Any]:
        """Everything needed to continue learning; must load with ``torch.load(weights_only=True)``
        (tensors, numbers, strings, lists, dicts: optimiser and module state dicts are fine)."""

    @abc.abstractmethod
    def load_state_dict(self, state: dict[str, Any], parts: str = "all") -> None:
        """Restore from :meth:`state_dict`. ``parts="actor"`` loads the actor (and its observation
        normaliser) only, for warm starts; wider inputs keep their new columns at zero weight."""

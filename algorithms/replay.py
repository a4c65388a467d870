"""Replay for SAC on the env's device: uniform, prioritized (TorchRL's or a torch-native sampler),
and recent-biased (a small store of the newest transitions mixed into every batch)."""

from __future__ import annotations

from typing import Any, Iterator

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.data.replay_buffers import PrioritizedSampler, RandomSampler, Sampler

from ampbench.algorithms.config import ReplayConfig

WEIGHT_KEY = "priority_weight"  # where TorchRL (0.13/0.14) puts importance weights


class TorchPrioritizedSampler(Sampler):
    """Proportional prioritized sampling whose sum and min trees are device tensors."""

    # Why: TorchRL's PrioritizedSampler keeps its segment trees in C++ on the CPU (PyPI wheels
    # carry no CUDA tree), so every batch and every priority update crosses the host-device
    # boundary. Here the trees live on the device as one flat tensor per level. They are 64-ary,
    # not binary: a batch's descent and a priority update then cost ~4 levels of a few wide
    # kernels (gather a [batch, 64] block, cumsum / sum / amin it) instead of ~24 levels of tiny
    # ones at 1e7 items, and a GPU's time here is kernel launches, not arithmetic. A touched parent
    # is recomputed from its children (exact, no drift). Semantics match TorchRL's: stored value
    # (p + eps) ** alpha, new items get the max priority seen, weight (p_i / p_min) ** -beta.
    FANOUT = 64

    def __init__(
        self,
        max_capacity: int,
        alpha: float,
        beta: float,
        eps: float = 1e-8,
        device: torch.device | str | None = None,
    ) -> None:
        super().__init__()
        self._max_capacity, self._alpha, self._beta, self._eps = int(max_capacity), alpha, beta, eps
        self.device = torch.device(device or "cpu")
        self._init()

    def _init(self) -> None:
        # level 0 holds the leaves; each level is padded to whole blocks of FANOUT children
        k, n, self._sums, self._mins = self.FANOUT, self._max_capacity, [], []
        while True:
            size = -(-n // k) * k if n > 1 else 1  # the root needs no padding
            self._sums.append(torch.zeros(size, dtype=torch.float64, device=self.device))
            self._mins.append(torch.full((size,), float("inf"), dtype=torch.float64, device=self.device))
            if n == 1:
                break
            n = -(-n // k)
        self._max_priority = torch.ones((), dtype=torch.float64, device=self.device)

    def total(self) -> torch.Tensor:
        """Sum of the stored values (the root)."""
        return self._sums[-1][0]

    def min_value(self) -> torch.Tensor:
        """Smallest stored value (inf while empty)."""
        return self._mins[-1][0]

    def _write(self, index: torch.Tensor, value: torch.Tensor) -> None:
        node = index.to(self.device, torch.long).reshape(-1)
        self._sums[0][node] = value
        self._mins[0][node] = value
        for level in range(1, len(self._sums)):
            node = node // self.FANOUT  # duplicates write the same recomputed value
            self._sums[level][node] = self._sums[level - 1].view(-1, self.FANOUT)[node].sum(1)
            self._mins[level][node] = self._mins[level - 1].view(-1, self.FANOUT)[node].amin(1)

    def extend(self, index: torch.Tensor) -> None:
        index = torch.as_tensor(index, device=self.device).reshape(-1)
        value = ((self._max_priority + self._eps) ** self._alpha).expand(index.shape[0])
        self._write(index, value)

    def add(self, index: int) -> None:
        self.extend(torch.as_tensor([index]))

    def sample(self, storage: Any, batch_size: int) -> tuple[torch.Tensor, dict]:
        mass = torch.rand(batch_size, device=self.device, dtype=torch.float64) * self.total()
        node = torch.zeros(batch_size, dtype=torch.long, device=self.device)
        slot = torch.arange(self.FANOUT, device=self.device)
        for level in range(len(self._sums) - 2, -1, -1):
            children = self._sums[level].view(-1, self.FANOUT)[node]  # [batch, FANOUT]
            below = children.cumsum(1) - children  # mass before each child
            # the last child whose preceding mass is within the draw, never an empty one (rounding)
            child = torch.where((below <= mass.unsqueeze(1)) & (children > 0), slot, 0).amax(1)
            mass = mass - below.gather(1, child.unsqueeze(1)).squeeze(1)
            node = node * self.FANOUT + child
        index = node.clamp_max(len(storage) - 1)
        weight = (self._sums[0][index] / self.min_value()).pow(-self._beta).float()
        return index, {WEIGHT_KEY: weight}

    @torch.no_grad()
    def update_priority(self, index: torch.Tensor, priority: torch.Tensor, **kwargs: Any) -> None:
        priority = torch.as_tensor(priority, device=self.device, dtype=torch.float64).reshape(-1).detach()
        self._max_priority = torch.maximum(self._max_priority, priority.max())
        self._write(torch.as_tensor(index), (priority + self._eps) ** self._alpha)

    def leaf_values(self, n: int) -> torch.Tensor:
        """Stored ``(p + eps) ** alpha`` of the first ``n`` items."""
        return self._sums[0][:n]

    def _empty(self) -> None:
        self._init()

    def state_dict(self) -> dict[str, Any]:
        return {"sums": list(self._sums), "mins": list(self._mins), "max_priority": self._max_priority}

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        for own, saved in zip(self._sums + self._mins, state_dict["sums"] + state_dict["mins"]):
            own.copy_(saved)
        self._max_priority.copy_(state_dict["max_priority"])

    def dumps(self, path: str) -> None:
        torch.save(self.state_dict(), f"{path}/torch_prioritized_sampler.pt")

    def loads(self, path: str) -> None:
        self.load_state_dict(torch.load(f"{path}/torch_prioritized_sampler.pt", weights_only=True))


def _buffer(capacity: int, device: torch.device, sampler: Sampler) -> TensorDictReplayBuffer:
    # LazyTensorStorage allocates all `capacity` rows on the device at the first write; no batch
    # size here: every sample() call passes its own (one or several batches at once)
    return TensorDictReplayBuffer(storage=LazyTensorStorage(capacity, device=device), sampler=sampler)


def _flat(td: TensorDictBase) -> dict[str, torch.Tensor]:
    return {
        "|".join(k) if isinstance(k, tuple) else k: v
        for k, v in td.items(include_nested=True, leaves_only=True)
    }


def _unflat(d: dict[str, torch.Tensor], device: torch.device) -> TensorDict:
    n = next(iter(d.values())).shape[0]
    return TensorDict({tuple(k.split("|")): v.to(device) for k, v in d.items()}, batch_size=[n])


class Replay:
    """The learner's replay: ``extend`` flat transitions, ``sample`` a batch, ``update_priority``."""

    def __init__(self, cfg: ReplayConfig, batch_size: int, device: torch.device | str) -> None:
        if cfg.kind not in ("uniform", "prioritized", "recent"):
            raise ValueError(f"replay.kind must be uniform | prioritized | recent, got {cfg.kind!r}")
        self.cfg, self.batch_size, self.device = cfg, int(batch_size), torch.device(device)
        self.prioritized = cfg.kind == "prioritized"
        self.sampler = self._make_sampler() if self.prioritized else RandomSampler()
        self.recent_batch = 0
        if cfg.kind == "recent":
            if not 0.0 <= cfg.recent_fraction <= 1.0:
                raise ValueError(f"replay.recent_fraction must be in [0, 1], got {cfg.recent_fraction}")
            self.recent_batch = int(round(self.batch_size * cfg.recent_fraction))
            self.recent = _buffer(cfg.recent_capacity, self.device, RandomSampler())
        self.main = _buffer(cfg.capacity, self.device, self.sampler)

    def _make_sampler(self) -> Sampler:
        c = self.cfg
        sampler = c.sampler
        if sampler == "auto":
            # measured (algorithms/bench.py): TorchRL's C++ tree wins on the CPU, the device tree
            # wins where the storage is on a GPU (no host round trip per batch)
            sampler = "torch" if self.device.type == "cuda" else "torchrl"
        if sampler == "torch":
            return TorchPrioritizedSampler(c.capacity, c.alpha, c.beta, c.priority_eps, self.device)
        if sampler == "torchrl":
            # TorchRL's tree lives on the CPU: indices and priorities cross the bus every batch.
            # Pinned to the CPU: for a CUDA storage TorchRL would otherwise build its CUDA tree, which
            # its PyPI wheels lack ("require a TorchRL CUDA wheel", measured with 0.13.3 on an H100).
            try:
                return PrioritizedSampler(c.capacity, c.alpha, c.beta, eps=c.priority_eps, device="cpu")
            except TypeError:  # a TorchRL without the argument keeps its tree on the CPU anyway
                return PrioritizedSampler(c.capacity, c.alpha, c.beta, eps=c.priority_eps)
        raise ValueError(f"replay.sampler must be auto | torch | torchrl, got {c.sampler!r}")

    def __len__(self) -> int:
        return len(self.main)

    def extend(self, td: TensorDictBase) -> None:
        """Add a flat batch of transitions (to both stores for ``recent``)."""
        self.main.extend(td)
        if self.recent_batch:
            self.recent.extend(td)

    def set_progress(self, step: int) -> None:
        """Anneal the IS exponent beta linearly to 1 over ``beta_steps`` vectorised steps."""
        if self.prioritized:
            frac = min(1.0, step / max(1, self.cfg.beta_steps))
            self.sampler._beta = self.cfg.beta + (1.0 - self.cfg.beta) * frac

    def sample(self) -> TensorDictBase:
        """A ``batch_size`` batch; ``recent``: its first ``recent_batch`` rows are from the recent store."""
        return next(self.sample_batches(1))

    def sample_batches(self, k: int) -> Iterator[TensorDictBase]:
        """``k`` batches for one iteration's updates, lazily.

        Uniform and recent draw all ``k`` in one call per store (with replacement, so the same law as
        ``k`` calls) and yield slices: TorchRL's per-call overhead is paid once, not ``k`` times.
        Prioritized draws each batch when it is asked for, after the previous update's priorities.
        """
        if self.prioritized:
            for _ in range(k):
                yield self.main.sample(self.batch_size)
            return
        if k <= 0:
            return
        mb = self.batch_size - self.recent_batch
        main = self.main.sample(k * mb)
        if not self.recent_batch:
            for i in range(k):
                yield main[i * mb : (i + 1) * mb]
            return
        rb = self.recent_batch
        recent = self.recent.sample(k * rb)
        keys = [key for key in main.keys(True, True) if key != "index"]
        for i in range(k):
            yield torch.cat(
                [recent[i * rb : (i + 1) * rb].select(*keys), main[i * mb : (i + 1) * mb].select(*keys)], 0
            )

    def update_priority(self, index: torch.Tensor, td_error: torch.Tensor) -> None:
        if self.prioritized:
            self.main.update_priority(index, td_error.detach())

    def state_dict(self, with_contents: bool) -> dict[str, Any]:
        """Counters always; the stored transitions and priorities when ``with_contents``."""
        state: dict[str, Any] = {"kind": self.cfg.kind, "beta": float(getattr(self.sampler, "_beta", 0.0))}
        if not with_contents:
            return state
        for name in ("main", "recent") if self.recent_batch else ("main",):
            rb: TensorDictReplayBuffer = getattr(self, name)
            n = len(rb)
            state[name] = {
                "len": n,
                "cursor": int(rb._writer._cursor),
                "data": _flat(rb.storage[:n]) if n else {},
            }
        if self.prioritized and len(self):
            state["priorities"] = self._leaf_values(len(self))
            state["max_priority"] = self._max_priority()
        return state

    def _leaf_values(self, n: int) -> torch.Tensor:
        if isinstance(self.sampler, TorchPrioritizedSampler):
            return self.sampler.leaf_values(n).clone()
        return torch.as_tensor(self.sampler._sum_tree[torch.arange(n)], dtype=torch.float64)

    def _max_priority(self) -> Any:
        if isinstance(self.sampler, TorchPrioritizedSampler):
            return self.sampler._max_priority.clone()
        return self.sampler._max_priority[0]

    def load_state_dict(self, state: dict[str, Any]) -> None:
        if state["kind"] != self.cfg.kind:
            raise ValueError(f"checkpoint replay kind {state['kind']!r} != configured {self.cfg.kind!r}")
        if self.prioritized:
            self.sampler._beta = state["beta"]
        for name in ("main", "recent"):
            if name in state and state[name]["len"]:
                rb = getattr(self, name)
                rb.empty()
                rb.extend(_unflat(state[name]["data"], self.device))
                rb._writer._cursor = state[name]["cursor"]
        if "priorities" in state:
            self._restore_priorities(state["priorities"], state["max_priority"])

    def _restore_priorities(self, values: torch.Tensor, max_priority: Any) -> None:
        idx = torch.arange(values.shape[0])
        if isinstance(self.sampler, TorchPrioritizedSampler):
            self.sampler._write(idx.to(self.device), values.to(self.device))
            self.sampler._max_priority.copy_(max_priority)
        else:
            self.sampler._sum_tree[idx] = values.float()
            self.sampler._min_tree[idx] = values.float()
            self.sampler._max_priority = (max_priority, None)

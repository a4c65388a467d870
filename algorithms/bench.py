"""Throughput benchmarks: a learner's env steps/s and updates/s with phase timings, and replay samplers."""

from __future__ import annotations

import dataclasses
import re
import sys
import time
from pathlib import Path
from typing import Any, Callable

import torch
from tensordict import TensorDict

from ampbench.algorithms.base import Learner
from ampbench.algorithms.config import ReplayConfig
from ampbench.algorithms.replay import Replay


def _sync(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def _device_name(device: torch.device) -> str:
    return torch.cuda.get_device_name(device) if device.type == "cuda" else "cpu"


def _phase_plan(learner: Learner) -> tuple[tuple[str, ...], Callable[[Any, dict], int]] | None:
    """Phase names and the timed iteration: off-policy (collect / sample / update), on-policy
    (collect / update), or None for a learner without those parts."""
    if all(hasattr(learner, a) for a in ("collect", "replay", "train_step")):
        return ("collect", "sample", "update"), _phase_iteration
    if all(hasattr(learner, a) for a in ("collect", "learn")):
        return ("collect", "update"), _on_policy_iteration
    return None


def _timed(fn: Callable[[], Any], device: torch.device) -> float:
    """Seconds ``fn`` takes, synchronised at both ends (the phase boundaries)."""
    _sync(device)
    start = time.perf_counter()
    fn()
    _sync(device)
    return time.perf_counter() - start


class _Split:
    """Times a learner's parts inside its collect phase by wrapping them for the timed half only.

    Physics (``env.physics.step``), the env step around it (``step_and_maybe_reset``: physics +
    task code + resets), action selection (SAC's ``_act_graph``) and the replay writes (n-step
    window and replay extend); each wrapper synchronises at its ends like the phase timings.
    """

    PARTS = (
        ("env", "step_and_maybe_reset", "env"),
        ("physics", "step", "physics"),
        ("learner", "_act_graph", "policy"),
        ("window", "push", "replay_write"),
        ("replay", "extend", "replay_write"),
    )

    def __init__(self, learner: Any, device: torch.device) -> None:
        self.times: dict[str, float] = {"env": 0.0, "physics": 0.0, "policy": 0.0, "replay_write": 0.0}
        self._undo: list[tuple[Any, str, Any]] = []
        owners = {
            "learner": learner,
            "env": getattr(learner, "env", None),
            "physics": getattr(getattr(learner, "env", None), "physics", None),
            "window": getattr(learner, "window", None),
            "replay": getattr(learner, "replay", None),
        }
        for owner, attr, part in self.PARTS:
            obj = owners[owner]
            if obj is not None and hasattr(obj, attr):
                self._wrap(obj, attr, part, device)

    def _wrap(self, obj: Any, attr: str, part: str, device: torch.device) -> None:
        fn, own = getattr(obj, attr), obj.__dict__.get(attr, _MISSING)
        times = self.times

        def timed(*args, **kwargs):
            _sync(device)
            t = time.perf_counter()
            out = fn(*args, **kwargs)
            _sync(device)
            times[part] += time.perf_counter() - t
            return out

        setattr(obj, attr, timed)
        self._undo.append((obj, attr, own))

    def restore(self) -> None:
        for obj, attr, own in reversed(self._undo):
            if own is _MISSING:
                delattr(obj, attr)  # the class's method shows through again
            else:
                setattr(obj, attr, own)

    def shares(self, phases: dict[str, float], iterations: int) -> dict[str, Any]:
        """Seconds per iteration and shares of physics, task code, policy, replay, updates and the rest."""
        t = self.times
        split = {
            "physics": t["physics"],
            "task": t["env"] - t["physics"],
            "policy": t["policy"],
            "replay": t["replay_write"] + phases.get("sample", 0.0),
            "update": phases["update"],
        }
        split["other"] = max(0.0, phases["collect"] - t["env"] - t["policy"] - t["replay_write"])
        total = sum(split.values()) or 1.0
        return {
            "split_s_per_iteration": {k: v / max(1, iterations) for k, v in split.items()},
            "split_share": {k: v / total for k, v in split.items()},
        }


_MISSING = object()


def _phase_iteration(learner: Any, phases: dict[str, float]) -> int:
    """One SAC-style iteration split into collect / sample / update; returns updates done."""
    dev = learner.device
    phases["collect"] += _timed(learner.collect, dev)
    learner.step += 1
    learner.replay.set_progress(learner.step)
    learner._credit += learner.cfg.updates_per_step
    n = int(learner._credit)
    learner._credit -= n
    batches = learner.replay.sample_batches(n)  # lazy: prioritized draws each batch when asked
    for i in range(n):
        disc = learner.amp is not None and i < learner.amp_cfg.updates_per_iteration
        box: dict[str, Any] = {}
        phases["sample"] += _timed(lambda: box.setdefault("b", next(batches)), dev)
        phases["update"] += _timed(lambda: learner.train_step(box["b"], disc), dev)
    return n


def _on_policy_iteration(learner: Any, phases: dict[str, float]) -> int:
    """One PPO-style iteration split into collect (the rollout) / update (GAE and minibatches)."""
    dev, updates0, box = learner.device, learner.updates, {}
    phases["collect"] += _timed(lambda: box.setdefault("rollout", learner.collect()), dev)
    phases["update"] += _timed(lambda: learner.learn(box["rollout"]), dev)
    return learner.updates - updates0


def bench_learner(learner: Learner, seconds: float) -> dict[str, Any]:
    """Env steps/s and updates/s over ``seconds`` (after warm-up), then phase timings."""
    # The first half runs iterate() untouched (one sync at each end: the honest throughput); the
    # second half, for learners with collect/sample/update or collect/update phases, synchronises at every
    # phase boundary to attribute time (this removes overlap, so its total is a bit slower).
    device = getattr(learner, "device", None) or learner.env.device or torch.device("cpu")
    warmup = int(getattr(getattr(learner, "cfg", None), "warmup_steps", 0))
    done = 0
    # fill replay and trigger compilation and graph capture first: each update graph is captured on
    # its 4th call, and SAC's discriminator graph is called once per iteration
    while learner.step <= warmup + 5 or done < 5:
        learner.iterate()
        done += 1
    if device.type == "cuda":
        torch.cuda.reset_peak_memory_stats(device)
    updates0, step0 = getattr(learner, "updates", 0), learner.step
    _sync(device)
    start = time.perf_counter()
    while time.perf_counter() - start < seconds / 2:
        learner.iterate()
    _sync(device)
    wall = time.perf_counter() - start
    steps = learner.step - step0
    result: dict[str, Any] = {
        "device": _device_name(device),
        "num_envs": learner.num_envs,
        "seconds": wall,
        "iterations": steps,
        "env_steps_per_s": steps * learner.num_envs / wall,
        "updates_per_s": (getattr(learner, "updates", 0) - updates0) / wall,
    }
    plan = _phase_plan(learner)
    if plan is not None:
        names, step_fn = plan
        phases = dict.fromkeys(names, 0.0)
        n_updates, n_iters = 0, 0
        split = _Split(learner, device)
        try:
            start = time.perf_counter()
            while time.perf_counter() - start < seconds / 2:
                n_updates += step_fn(learner, phases)
                n_iters += 1
        finally:
            split.restore()
        result.update(split.shares(phases, n_iters))
        total = sum(phases.values())
        result["phase_s_per_iteration"] = {k: v / max(1, n_iters) for k, v in phases.items()}
        result["phase_share"] = {k: v / total for k, v in phases.items()} if total > 0 else {}
        result["update_ms"] = 1e3 * phases["update"] / max(1, n_updates)
        if "sample" in phases:
            result["sample_ms"] = 1e3 * phases["sample"] / max(1, n_updates)
    graphs = learner.cuda_graphs()
    if graphs:
        result["cuda_graphs_captured"] = graphs
    if device.type == "cuda":
        result["peak_memory_gib"] = torch.cuda.max_memory_allocated(device) / 2**30
    return result


def profile_learner(learner: Learner, iterations: int, out_dir: Path, top: int = 12) -> dict[str, Any]:
    """torch.profiler of ``iterations`` iterations: ops.txt (table), trace.json (Chrome) and the top kernels.

    On CUDA the shares are of the summed kernel time (kernels replayed from CUDA graphs included); on the
    CPU of the summed self time of the ops. Run once more with algo.cuda_graph=false to see the ops that
    launch each kernel."""
    from torch.profiler import ProfilerActivity, profile

    device = getattr(learner, "device", None) or torch.device("cpu")
    cuda = device.type == "cuda"
    activities = [ProfilerActivity.CPU] + ([ProfilerActivity.CUDA] if cuda else [])
    _sync(device)
    with profile(activities=activities) as prof:
        start = time.perf_counter()
        for _ in range(iterations):
            learner.iterate()
        _sync(device)
        wall_s = time.perf_counter() - start
    out_dir.mkdir(parents=True, exist_ok=True)
    sort = "self_device_time_total" if cuda else "self_cpu_time_total"
    events = prof.key_averages()
    (out_dir / "ops.txt").write_text(events.table(sort_by=sort, row_limit=80) + "\n")
    prof.export_chrome_trace(str(out_dir / "trace.json"))
    if cuda:  # kernels only: an op's device time is also counted in its kernels' rows
        rows = [
            (e.key, e.self_device_time_total)
            for e in events
            if e.device_type == torch.autograd.DeviceType.CUDA
        ]
        # a profiler that files kernels under the CPU: every row with device time (ops included)
        rows = rows or [(e.key, e.self_device_time_total) for e in events if e.self_device_time_total > 0]
    else:
        rows = [(e.key, e.self_cpu_time_total) for e in events]
    total_us = sum(t for _, t in rows) or 1.0
    rows.sort(key=lambda r: -r[1])
    result = {
        "iterations": iterations,
        "dir": str(out_dir),
        "clock": "kernels" if cuda else "cpu_ops",
        "total_ms_per_iteration": total_us / 1e3 / iterations,
        "wall_ms_per_iteration": 1e3 * wall_s / iterations,
        "top": [
            {"name": k[:120], "ms_per_iteration": t / 1e3 / iterations, "share": t / total_us}
            for k, t in rows[:top]
        ],
    }
    if cuda:
        # kernel time over wall time: well below 1, the GPU waits on the host (launches, Python)
        result["gpu_busy"] = total_us / 1e6 / wall_s if wall_s > 0 else 0.0
        result["kernel_classes"] = {
            name: {"ms_per_iteration": t / 1e3 / iterations, "share": t / total_us}
            for name, t in kernel_class_times(rows).items()
        }
    return result


# Kernel families by name (first match wins): matrix products (cuBLAS / CUTLASS), kernels that
# torch.compile's inductor generated (fused elementwise work and reductions), Warp kernels (MuJoCo
# Warp's physics), copies and gathers, optimiser steps, torch's other eager kernels (elementwise
# and reductions, one launch per op), and the rest.
_KERNEL_CLASSES = (
    ("gemm", re.compile(r"gemm|cutlass|xmma|cublas|wgmma|splitk", re.I)),
    ("fused_triton", re.compile(r"^triton_")),
    ("warp_physics", re.compile(r"_cuda_kernel_(forward|backward)")),
    ("copy_gather", re.compile(r"copy|memcpy|memset|index|gather|scatter|fill", re.I)),
    ("optimizer", re.compile(r"adam|multi_tensor_apply", re.I)),
    ("eager_elementwise", re.compile(r"at::native::|elementwise|reduce_kernel")),
)


def kernel_class(name: str) -> str:
    """The family of a CUDA kernel by its name (``_KERNEL_CLASSES``), or ``other``."""
    for cls, pattern in _KERNEL_CLASSES:
        if pattern.search(name):
            return cls
    return "other"


def kernel_class_times(rows: list[tuple[str, float]]) -> dict[str, float]:
    """Summed time per kernel family of ``(kernel name, time)`` rows, largest first."""
    totals: dict[str, float] = {}
    for name, t in rows:
        cls = kernel_class(name)
        totals[cls] = totals.get(cls, 0.0) + t
    return dict(sorted(totals.items(), key=lambda kv: -kv[1]))


def _synthetic_transitions(n: int, obs_dim: int, act_dim: int, device: torch.device) -> TensorDict:
    return TensorDict(
        {
            "observation": torch.randn(n, obs_dim, device=device),
            "action": torch.rand(n, act_dim, device=device),
            "steps_to_next_obs": torch.ones(n, 1, device=device),
            "next": {
                "observation": torch.randn(n, obs_dim, device=device),
                "reward": torch.randn(n, 1, device=device),
                "done": torch.zeros(n, 1, dtype=torch.bool, device=device),
                "terminated": torch.zeros(n, 1, dtype=torch.bool, device=device),
            },
        },
        batch_size=[n],
        device=device,
    )


def bench_replay(
    cfg: ReplayConfig,
    batch_size: int,
    device: torch.device | str,
    seconds: float = 5.0,
    obs_dim: int = 48,
    act_dim: int = 12,
    fill_chunk: int = 4096,
) -> dict[str, Any]:
    """Sample + priority-update time per batch of a replay filled to capacity (one sync per phase)."""
    device = torch.device(device)
    replay = Replay(cfg, batch_size, device)
    chunk = _synthetic_transitions(min(fill_chunk, cfg.capacity), obs_dim, act_dim, device)
    while len(replay) < cfg.capacity:
        replay.extend(chunk[: cfg.capacity - len(replay)])
    sample_s = update_s = 0.0
    n = 0
    start = time.perf_counter()
    while time.perf_counter() - start < seconds or n < 3:
        box: dict[str, Any] = {}
        sample_s += _timed(lambda: box.setdefault("b", replay.sample()), device)
        td_error = torch.rand(batch_size, device=device)
        if replay.prioritized:
            update_s += _timed(lambda: replay.update_priority(box["b"]["index"], td_error), device)
        n += 1
    return {
        "device": _device_name(device),
        "kind": cfg.kind,
        "sampler": cfg.sampler if replay.prioritized else "",
        "capacity": cfg.capacity,
        "batch_size": batch_size,
        "batches": n,
        "sample_ms": 1e3 * sample_s / n,
        "update_priority_ms": 1e3 * update_s / n,
    }


def compare_prioritized(
    capacity: int, batch_size: int, device: torch.device | str, seconds: float = 5.0
) -> list[dict[str, Any]]:
    """Uniform vs prioritized (torch-native tree) vs prioritized (TorchRL's CPU tree), same sizes."""
    base = ReplayConfig(capacity=capacity)
    cfgs = [
        base,
        dataclasses.replace(base, kind="prioritized", sampler="torch"),
        dataclasses.replace(base, kind="prioritized", sampler="torchrl"),
    ]
    rows = []
    for c in cfgs:
        rows.append(bench_replay(c, batch_size, device, seconds))
        print(
            f"bench replay: {c.kind} {c.sampler if c.kind == 'prioritized' else ''} "
            f"{rows[-1]['sample_ms']:.3f} ms/sample",
            file=sys.stderr,
            flush=True,
        )  # progress
    return rows

"""Where a study's runs (and a packed `ampbench run` multirun's) run: slots, one per run at a time
(N on the CPU, k per card on CUDA), each run's process pinned to its card, and the packing check
that k runs fit a card's free memory (a finished run's recorded footprint, else a short probe).
"""

from __future__ import annotations

import os
import subprocess
import sys
from dataclasses import dataclass
from fnmatch import fnmatch
from pathlib import Path
from typing import Any, Callable, Optional

from ampbench.commands.study import RunSpec, StudyPlan
from ampbench.core.errors import UserError
from ampbench.core.runstore import RunStore
from ampbench.core.threads import share_cores


@dataclass
class Slot:
    gpu: Optional[int] = None  # CUDA_VISIBLE_DEVICES of the process, None on CPU
    proc: Optional[subprocess.Popen] = None
    run: Any = None  # the study's RunSpec, or `ampbench run`'s job index
    cpu_runs: int = 1  # runs side by side on the CPU (their torch threads share the cores)


def slots_for(max_parallel: int, runs_per_gpu: int, gpus: Optional[list[int]]) -> list[Slot]:
    """max_parallel slots on CPU; runs_per_gpu per card of ``gpus`` (None: all visible) on CUDA.

    The one slot layout of a study and of a packed `ampbench run` multirun (run.runs_per_gpu)."""
    import torch

    if not torch.cuda.is_available():
        return [Slot(cpu_runs=max_parallel) for _ in range(max_parallel)]
    gpus = gpus if gpus is not None else list(range(torch.cuda.device_count()))
    return [Slot(gpu=g) for g in gpus for _ in range(runs_per_gpu)]


def start_process(slot: Slot, argv: list[str], log_path: Optional[Path]) -> subprocess.Popen:
    """A run's own process in its slot, pinned to the slot's card (CUDA_VISIBLE_DEVICES); its
    output to ``log_path`` (None: this process's), in a session of its own (a Ctrl-C of the
    terminal reaches the parent only, which stops its runs gracefully)."""
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    if slot.gpu is not None:
        env["CUDA_VISIBLE_DEVICES"] = visible_device(slot.gpu)
    share_cores(env, slot.cpu_runs)
    if log_path is None:
        return subprocess.Popen(argv, env=env, start_new_session=True)
    with open(log_path, "ab") as out:
        return subprocess.Popen(argv, stdout=out, stderr=subprocess.STDOUT, env=env, start_new_session=True)


def visible_device(gpu: int) -> str:
    """CUDA_VISIBLE_DEVICES of a child pinned to card ``gpu`` as this process numbers it: under a
    CUDA_VISIBLE_DEVICES of its own (a device call, a SLURM allocation), the gpu-th entry of it."""
    seen = [d.strip() for d in os.environ.get("CUDA_VISIBLE_DEVICES", "").split(",") if d.strip()]
    return seen[gpu] if gpu < len(seen) else str(gpu)


def make_slots(plan: StudyPlan, only: Optional[list[str]] = None) -> list[Slot]:
    """The study's slots (slots_for), after the packing memory check on CUDA."""
    cfg = plan.cfg
    slots = slots_for(cfg.max_parallel, cfg.runs_per_gpu, cfg.gpus)
    gpus = sorted({s.gpu for s in slots if s.gpu is not None})
    if gpus:
        runs = [r for r in plan.runs if not only or any(fnmatch(r.id, p) for p in only)]
        check_memory(
            cfg.runs_per_gpu,
            gpus,
            lambda: study_peak(plan, runs, lambda ov: probe_peak(ov, gpus[0])),
            gpu_free_bytes,
            "study.runs_per_gpu",
        )
    return slots


# -- packing: k runs on a card only where k times one run's peak GPU memory fits ------------------
PROBE_SECONDS = 20.0  # the probe's training time: past SAC's warm-up and PPO's first iterations on a GPU


def gpu_free_bytes(gpu: int) -> int:
    import torch

    return int(torch.cuda.mem_get_info(gpu)[0])


def check_memory(
    k: int,
    gpus: list[int],
    peak: Callable[[], Optional[tuple[int, str]]],
    free: Callable[[int], int],
    knob: str,
) -> None:
    """A clear error when k runs of ``peak()`` bytes each exceed a card's ``free(gpu)`` bytes.

    ``peak()`` is asked only when there is a card: (bytes, where the number comes from: a
    finished run, or a probe), or None (nothing to go by: no check).
    """
    if not gpus:
        return
    found = peak()
    if found is None:
        return
    one, source = found
    need = k * one
    for g in gpus:
        have = free(g)
        if need > have:
            raise UserError(
                f"{knob}={k} runs of {one / 2**30:.1f} GiB each ({source}) need {need / 2**30:.1f} GiB, "
                f"GPU {g} has {have / 2**30:.1f} GiB free: lower {knob}"
            )


# A process's CUDA context and libraries (cuBLAS, MuJoCo Warp's modules) beside torch's allocator:
# 0.96 GiB in the H100 OOM report of 2026-12-22 (16.39 GiB in use, 15.43 reserved by torch)
CUDA_CONTEXT_BYTES = 1 << 30


def footprint(meta: dict) -> Optional[int]:
    """The card memory one run of this meta.json needs: torch's peak reserve (else its peak of live
    tensors, all older runs recorded), MuJoCo Warp's own peak, plus the CUDA context. Tensors alone
    undercount: five AMP+SAC runs of 13.7 GiB peak tensors each passed the check on an H100 and ran
    out of memory at 16.4 GiB each."""
    peak = meta.get("peak_gpu_reserved_bytes") or meta.get("peak_gpu_memory_bytes")
    if not peak:
        return None
    return int(peak) + int(meta.get("peak_physics_gpu_bytes") or 0) + CUDA_CONTEXT_BYTES


def recorded_peak(run_dirs) -> Optional[int]:
    """The largest footprint the finished runs among these folders recorded in meta.json."""
    peaks = [footprint(RunStore(d).meta()) for d in run_dirs if (Path(d) / "meta.json").is_file()]
    peaks = [p for p in peaks if p]
    return max(peaks) if peaks else None


def study_peak(plan: StudyPlan, runs: list[RunSpec], probe=None) -> Optional[tuple[int, str]]:
    """The largest footprint among ``runs``' (stage, arm) groups: a group's largest recorded peak, else,
    with packing, a probe of the group's first run (arms differ in size, and so do stages: a wave
    run's contacts take MuJoCo Warp more memory than a flat one's; seeds do not differ)."""
    groups = {(r.stage, r.arm): r for r in reversed(runs)}
    found: dict[tuple[str, str], tuple[int, str]] = {}
    for (stage, arm), first in sorted(groups.items()):
        peak = recorded_peak([plan.run_dir(r) for r in plan.runs if (r.stage, r.arm) == (stage, arm)])
        if peak is not None:
            found[stage, arm] = (peak, f"the largest recorded peak of {stage}/{arm}, with the CUDA context")
        elif plan.cfg.runs_per_gpu > 1:  # one run per card: nothing to pack, no probe's minutes spent
            found[stage, arm] = (
                (probe or probe_peak)(first.overrides),
                f"a {PROBE_SECONDS:.0f}-s probe of {stage}/{arm}",
            )
    return max(found.values(), key=lambda f: f[0]) if found else None


def probe_peak(overrides: list[str], gpu: int = 0) -> int:
    """Train the run's config for PROBE_SECONDS in a throw-away folder on ``gpu``; its peak memory."""
    import tempfile

    dropped = (
        "runs_dir",
        "experiment",
        "run_name",
        "init_from",
        "resume",
        "budget.seconds",
        "eval.interval",
        "log.progress",
    )
    keep = [o for o in overrides if o.split("=", 1)[0].lstrip("+~") not in dropped]
    with tempfile.TemporaryDirectory(prefix="ampbench-probe-") as tmp:
        ov = [
            *keep,
            f"runs_dir={tmp}",
            "experiment=probe",
            f"budget.seconds={PROBE_SECONDS}",
            "eval.interval=0",
            "log.progress=false",
        ]
        proc = subprocess.run(
            [sys.executable, "-m", "ampbench.commands.cmd_run", "probe", *ov],
            capture_output=True,
            text=True,
            env={**os.environ, "CUDA_VISIBLE_DEVICES": visible_device(gpu)},
        )
        peak = footprint(RunStore(Path(tmp) / "probe" / "probe").meta())
        if proc.returncode != 0 or not peak:
            last = (proc.stderr.strip().splitlines() or ["no output"])[-1]
            raise UserError(
                f"the GPU memory probe (a {PROBE_SECONDS:.0f}-s run of the config) failed: {last}"
            )
        return int(peak)

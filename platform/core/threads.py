"""How many torch threads a CPU run takes: one rule for a run alone and for runs side by side.

A run alone takes two (one on a one-core machine) where OpenMP's waiting threads sleep
(OMP_WAIT_POLICY=PASSIVE, which the `ampbench` command sets before torch loads); runs that a study,
a packed multirun or a sweep starts side by side each get their share of the cores through
OMP_NUM_THREADS. Measured on this project's 2-core machine: docs/results.md, "CPU: training".
"""

from __future__ import annotations

import os

# Two: what this project's 2-core machine could measure. More cores may well pay for more, unmeasured.
LONE_RUN_THREADS = 2


def passive_waits() -> bool:
    """Whether OpenMP's waiting threads sleep in this process (OMP_WAIT_POLICY=PASSIVE)."""
    return os.environ.get("OMP_WAIT_POLICY", "").strip().upper() == "PASSIVE"


def lone_run_threads() -> int:
    """torch threads of a CPU run alone: two where waits sleep (one on one core), else one.

    Spinning waits made two threads 20 x slower than one beside other busy processes."""
    return min(LONE_RUN_THREADS, os.cpu_count() or 1) if passive_waits() else 1


def cpu_share(runs: int) -> int:
    """torch threads of each of ``runs`` runs side by side on this CPU: cores // runs, 1 to 2."""
    return max(1, min(LONE_RUN_THREADS, (os.cpu_count() or 1) // runs))


def share_cores(env: dict, runs: int) -> dict:
    """``env`` of a child that runs beside ``runs - 1`` others: OMP_NUM_THREADS its share, unless
    this process's environment already sets OMP_NUM_THREADS (the user's choice wins)."""
    if runs > 1 and "OMP_NUM_THREADS" not in os.environ:
        env["OMP_NUM_THREADS"] = str(cpu_share(runs))
    return env

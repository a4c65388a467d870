"""Typed config schema of a sweep (``sweep/`` group)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Optional


@dataclass
class SweepConfig:
    name: str = ""  # study name (defaults to the sweep config's name)
    storage: Optional[str] = (
        None  # None -> sqlite:///<sweep folder>/study.db; any Optuna URL or journal:<file>
    )
    direction: str = "maximize"
    n_trials: int = 20
    sampler: str = "tpe"  # tpe | random | grid | cmaes
    sampler_seed: int = 0
    pruner: str = "median"  # median | hyperband | none
    objective_metric: str = "task_reward"
    objective_reduce: str = "last_fraction"  # last_fraction | auc | last
    objective_fraction: float = 0.2
    objective_bounds: list[float] = field(default_factory=lambda: [0.0, 1.0])  # fixed normalisation
    seeds_per_trial: int = 1
    heartbeat_interval: int = 60  # s; stale trials of killed workers are failed/retried
    params: dict[str, Any] = field(default_factory=dict)  # search space: name -> spec
    cpu_params: dict[str, Any] = field(
        default_factory=dict
    )  # trials at scale=cpu: these specs replace params' (CPU-sized batches)
    trial_timeout_s: Optional[float] = (
        None  # s of training per run of a trial; past it the trial is PRUNED (checked per metrics row)
    )
    # Where the study runs and with how many workers, then the sampler's, pruner's and outputs' settings:
    folder: Optional[str] = None  # None -> runs/sweeps/<name>
    overrides: list[str] = field(default_factory=list)  # fixed Hydra overrides of every trial
    workers: int = 1  # local worker processes
    grace_period: Optional[int] = None  # s without heartbeat before a trial is stale (None: 2 x interval)
    max_retry: int = 1  # re-runs of a stale trial (0: it just ends FAIL)
    n_startup_trials: int = 5  # TPE / median pruner warm-up trials
    pruner_warmup_steps: int = 0  # median: report steps before pruning may start
    hyperband_min_resource: int = 1  # hyperband: smallest budget (report steps)
    hyperband_reduction_factor: int = 3
    importance: str = "ped_anova"  # ped_anova | fanova (needs scikit-learn)
    top_k: int = 10  # rows of the best-trials table in sensitivity.md

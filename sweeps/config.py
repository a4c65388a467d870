"""Typed config schema of a sweep (``sweep/`` group)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Optional


@dataclass
class SweepConfig:
    name: str = ""                         # study name (defaults to the sweep config's name)
    storage: Optional[str] = None          # None -> sqlite:///<sweep folder>/study.db; any Optuna URL or journal:<file>
    direction: str = "maximize"
    n_trials: int = 20
    sampler: str = "tpe"                   # tpe | random | grid | cmaes
    sampler_seed: int = 0
    pruner: str = "median"                 # median | hyperband | none
    objective_metric: str = "task_reward"
    objective_reduce: str = "last_fraction"   # last_fraction | auc
    objective_fraction: float = 0.2
    objective_bounds: list[float] = field(default_factory=lambda: [0.0, 1.0])  # fixed normalisation
    seeds_per_trial: int = 1
    heartbeat_interval: int = 60           # s; stale trials of killed workers are failed/retried
    params: dict[str, Any] = field(default_factory=dict)   # search space: name -> spec

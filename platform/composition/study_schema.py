"""Typed schema of a study (the `study` config group), registered in Hydra's ConfigStore.

A study is arms x stages x seeds: every arm (an override list, e.g. ``algo=sac_amp``) runs every
stage (``terrain=flat`` then ``terrain=wave``) for every seed. A stage with ``init_from: <earlier
stage>`` warm-starts each run from the run of the same arm (or ``arm.init_from_arm``) and the
same seed of that stage; the study waits for that run to complete. An arm with
``control_of: <arm>`` is a control run of that arm (e.g. a frozen policy) reported beside it.
Each yaml of ``platform/config/study/`` starts from ``study_schema``: a typo fails at once.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Optional

from omegaconf import MISSING


@dataclass
class ArmConfig:
    name: str = MISSING  # folder name of the arm's runs (<study>/<stage>/<arm>/seed=<k>)
    overrides: list[str] = field(default_factory=list)  # run overrides of this arm, e.g. [algo=sac_amp]
    stages: list[str] = field(default_factory=list)  # stages this arm runs; [] = every stage
    init_from_arm: Optional[str] = None  # warm-start from this arm's earlier stage (default: its own)
    control_of: Optional[str] = None  # this arm is a control run (e.g. a frozen policy) of that arm


@dataclass
class StageEvalConfig:
    rollout: bool = True  # `ampbench eval` of every run once it completed (eval.npz)
    interval: int = 0  # eval.interval of the runs (deterministic returns; 0 = off)
    episodes: int = 4  # eval.episodes
    seconds_per_command: float = 5.0  # eval.seconds_per_command of the rollout


@dataclass
class StageConfig:
    name: str = MISSING  # folder name of the stage (<study>/<stage>/)
    overrides: list[str] = field(default_factory=list)  # run overrides of this stage, e.g. [terrain=wave]
    total_env_steps: Optional[int] = None  # per-run budget in transitions (null = the config's)
    seconds: Optional[float] = None  # per-run budget in training seconds (budget.seconds)
    init_from: Optional[str] = None  # earlier stage whose same-seed run warm-starts each run
    eval: StageEvalConfig = field(default_factory=StageEvalConfig)


@dataclass
class StudyReportConfig:
    name: str = MISSING  # <study>/reports/<name>/
    stages: list[str] = field(default_factory=list)  # stages compared in it; [] = every stage
    metrics: list[str] = field(default_factory=list)  # [] = the report's defaults
    snapshots: bool = True  # MuJoCo offscreen snapshots in the gait section


@dataclass
class StudyConfig:
    name: str = MISSING  # runs/studies/<name>/ (study.runs_dir=... moves the root)
    runs_dir: str = "runs"  # root: the study lives in <runs_dir>/studies/<name>
    overrides: list[str] = field(default_factory=list)  # run overrides common to every run
    arms: list[ArmConfig] = field(default_factory=list)
    stages: list[StageConfig] = field(default_factory=list)
    seeds: list[int] = field(default_factory=lambda: [0])
    reports: list[StudyReportConfig] = field(default_factory=list)
    # How the runs are executed, not what they are: not part of the plan's hash.
    max_parallel: int = 1  # CPU: runs at once (one process each)
    runs_per_gpu: int = 1  # CUDA: runs at once per card (one process each, pinned)
    gpus: Optional[list[int]] = None  # CUDA device indices to use; null = all visible
    poll_s: float = 0.5  # how often the scheduler looks at its runs


# keys of StudyConfig that say how to execute the plan, not what it is
EXEC_KEYS = ("max_parallel", "runs_per_gpu", "gpus", "poll_s")


@dataclass
class StudyRoot:
    defaults: list[Any] = field(default_factory=lambda: [{"study": MISSING}, "_self_"])
    study: StudyConfig = MISSING


def register(cs) -> None:
    """Register the study schema and the root that `ampbench study` composes."""
    cs.store(group="study", name="study_schema", node=StudyConfig)
    cs.store(name="study_root", node=StudyRoot)

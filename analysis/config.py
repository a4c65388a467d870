"""Settings of the analysis and report: grid, statistics and gait thresholds in one place."""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass
class AnalysisConfig:
    """Every number the analysis uses; the report CLI overrides them from its flags."""

    x: str = "step"  # curve axis: step | env_steps | wall_time | episodes
    grid_step: float | None = None  # None -> 100 for `step`, 1/200 of the longest span otherwise
    normalise: bool = True  # global min-max over all groups and seeds of a metric
    final_last_n: int = 5  # final performance = mean of a run's last n logged values
    confidence: float = 0.95  # bootstrap interval level
    n_resamples: int = 2000  # bootstrap resamples
    bootstrap_seed: int = 0  # bootstrap random state (reports are reproducible)
    thresholds: dict[str, float] = field(default_factory=dict)  # metric -> value for time-to-threshold
    threshold_fraction: float = 0.8  # default threshold: this share of the metric's global range
    # Config keys (last dotted part) that never split groups: the seed, per-run names, resume flags.
    ignore_keys: tuple[str, ...] = ("seed", "run_name", "resume", "runs_dir")
    contact_force_threshold: float = 1.0  # N: a rollout foot is in stance above this force
    ref_height_threshold: float = 0.02  # m: a reference foot is in stance below this height
    cycle_points: int = 101  # samples of a normalised gait cycle (0..100 %)
    settle_time: float = 1.0  # s dropped after each command change before cutting cycles
    min_cycle_time: float = 0.2  # s: shorter "cycles" are contact chatter, not strides
    max_cycle_time: float = 3.0  # s: longer ones are stalls

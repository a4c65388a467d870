"""Objective of a trial: a reduction of one metric of a run's metrics table, normalised."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from ampbench.core.errors import RunPruned, UserError

REDUCTIONS = ("last_fraction", "auc", "last")


def check_objective(reduce: str, fraction: float, bounds) -> None:
    """Reject an objective definition that cannot be computed."""
    if reduce not in REDUCTIONS:
        raise UserError(f"sweep.objective_reduce must be one of {', '.join(REDUCTIONS)}, got {reduce!r}")
    if not 0.0 < fraction <= 1.0:
        raise UserError(f"sweep.objective_fraction must be in (0, 1], got {fraction}")
    if len(bounds) != 2 or not float(bounds[0]) < float(bounds[1]):
        raise UserError(f"sweep.objective_bounds must be [low, high] with low < high, got {list(bounds)}")


def reduce_metric(table: pd.DataFrame, metric: str, reduce: str, fraction: float) -> float:
    """The raw objective: mean over the last fraction of rows, mean-over-steps AUC, or last row."""
    if metric not in table.columns:
        raise KeyError(
            f"metric {metric!r} is not in the metrics table (columns: {', '.join(map(str, table.columns))})"
        )
    rows = table[[c for c in ("env_steps", metric) if c in table.columns]].dropna(subset=[metric])
    if rows.empty:
        raise ValueError(f"metric {metric!r} has no values yet")
    values = rows[metric].to_numpy(dtype=float)
    if reduce == "last":
        return float(values[-1])
    if reduce == "last_fraction":
        n = max(1, int(math.ceil(fraction * len(values))))
        return float(values[-n:].mean())
    # AUC divided by the span of env steps: a mean over training that weights rows by the
    # steps they cover, so trials with different log spacing stay comparable.
    if "env_steps" not in rows.columns or len(values) < 2:
        return float(values.mean())
    x = rows["env_steps"].to_numpy(dtype=float)
    span = x[-1] - x[0]
    return float(np.trapezoid(values, x) / span) if span > 0 else float(values.mean())


def normalise(value: float, bounds) -> float:
    """Map a raw value linearly so the configured bounds become 0 and 1 (no clipping)."""
    low, high = float(bounds[0]), float(bounds[1])
    return (value - low) / (high - low)


def read_metrics(run_dir: Path) -> pd.DataFrame:
    """The run's metrics table (metrics.csv of the run store)."""
    path = Path(run_dir) / "metrics.csv"
    if not path.is_file():
        raise FileNotFoundError(f"{path} does not exist: the run wrote no metrics")
    return pd.read_csv(path)


class PruningCallback:
    """Trainer callback: reports the objective so far to Optuna and stops a hopeless run."""

    def __init__(self, trial, metric: str, reduce: str, fraction: float, bounds, report: bool = True):
        self.trial, self.metric, self.reduce = trial, metric, reduce
        self.fraction, self.bounds, self.report = fraction, bounds, report
        self.rows: list[dict] = []
        self.pruned_at = None

    def on_log(self, step: int, row: dict) -> None:
        """Called by the trainer after each metrics row."""
        self.rows.append(dict(row))
        if not self.report or self.metric not in row:
            return
        try:
            raw = reduce_metric(pd.DataFrame(self.rows), self.metric, self.reduce, self.fraction)
        except ValueError:
            return  # no value of the metric yet (e.g. before the first update)
        value = normalise(raw, self.bounds)
        if not math.isfinite(value):
            return
        self.trial.report(value, int(step))
        if self.trial.should_prune():
            self.pruned_at = int(step)
            raise RunPruned(f"pruned by Optuna at step {step} (intermediate objective {value:.4g})")


class TimeLimitCallback:
    """Trainer callback: stops a trial's run once it has trained ``limit_s`` seconds (sweep.trial_timeout_s).

    Checked after each metrics row, so a run may overrun by one log interval. The run ends
    `pruned` and the trial PRUNED: a partial run is not scored as if it had finished.
    """

    def __init__(self, limit_s: float):
        import time

        self.limit_s, self._clock = float(limit_s), time.monotonic
        self.t0 = self._clock()

    def on_log(self, step: int, row: dict) -> None:
        elapsed = self._clock() - self.t0
        if elapsed > self.limit_s:
            raise RunPruned(
                f"trial time limit sweep.trial_timeout_s={self.limit_s:g} reached at step {step} "
                f"({elapsed:.0f} s)"
            )

"""The paper's curve metric: per-seed interpolation onto a common grid, global min-max, mean/std."""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ampbench.analysis.runs import Group, Run
from ampbench.core.errors import UserError

X_AXES = ("step", "env_steps", "wall_time", "episodes")
X_LABELS = {
    "step": "training steps (vectorised env steps)",
    "env_steps": "environment transitions",
    "wall_time": "wall-clock time (s)",
    "episodes": "finished episodes",
}


@dataclass
class Curve:
    """Mean and population std across a group's seeds of one metric on the common grid."""

    group: str
    metric: str
    x_key: str
    x: np.ndarray  # grid [G]
    values: np.ndarray  # per seed [S, G], NaN where a seed's run does not cover the grid point
    mean: np.ndarray  # [G]
    std: np.ndarray  # [G], 1/N
    n: np.ndarray  # [G] seeds covering each grid point
    normalised: bool
    bounds: tuple[float, float]  # (min, max) used for the global normalisation


def run_series(run: Run, metric: str, x_key: str) -> tuple[np.ndarray, np.ndarray]:
    """(x, y) of a run's metric: rows where both are logged, sorted by x, one value per x."""
    if x_key not in run.metrics.columns:
        raise UserError(f"run {run.name}: x axis {x_key!r} is not a column of its metrics.csv")
    x, y = run.column(x_key), run.column(metric)
    ok = np.isfinite(x) & np.isfinite(y)
    if not ok.any():
        raise UserError(f"run {run.name}: metric {metric!r} has no logged values")
    x, y = x[ok], y[ok]
    order = np.argsort(x, kind="stable")
    x, y = x[order], y[order]
    # Keep the last value of repeated x (a resumed run re-logging the same point).
    last = np.r_[x[1:] != x[:-1], True]
    return x[last], y[last]


MIN_POINTS = 50  # a curve of a short run still gets this many grid points


def default_grid_step(x_key: str, spans: list[float]) -> float:
    """The paper's 100 steps on the step axis where the longest run spans >= 50 of them, else
    1/50 of that span (short runs get ~50 points, not 5); 1/200 of the longest run on the others."""
    top = max(spans) if spans else 0.0
    if x_key == "step":
        return 100.0 if top >= 100.0 * MIN_POINTS or top <= 0 else top / MIN_POINTS
    return top / 200.0 if top > 0 else 1.0


def make_grid(series: list[tuple[np.ndarray, np.ndarray]], grid_step: float) -> np.ndarray:
    """Multiples of grid_step from the first one at or after the earliest x to the latest x."""
    if grid_step <= 0:
        raise UserError(f"grid step must be positive, got {grid_step}")
    lo = min(s[0][0] for s in series)
    hi = max(s[0][-1] for s in series)
    first = np.ceil(lo / grid_step - 1e-9) * grid_step
    count = int(np.floor((hi - first) / grid_step + 1e-9)) + 1
    return first + grid_step * np.arange(max(count, 0))


def interpolate(x: np.ndarray, y: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """Linear interpolation of one seed onto the grid; NaN outside the seed's logged range."""
    out = np.interp(grid, x, y)
    out[(grid < x[0] - 1e-9) | (grid > x[-1] + 1e-9)] = np.nan
    return out


def _stats(values: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean, population std (ddof 0, as in the paper) and count over seeds, ignoring NaN."""
    n = np.isfinite(values).sum(axis=0)
    filled = np.where(np.isfinite(values), values, 0.0)
    safe = np.maximum(n, 1)
    mean = filled.sum(axis=0) / safe
    var = (np.where(np.isfinite(values), values - mean, 0.0) ** 2).sum(axis=0) / safe
    nan = n == 0
    return np.where(nan, np.nan, mean), np.where(nan, np.nan, np.sqrt(var)), n


def curves(
    groups: list[Group],
    metric: str,
    x_key: str = "step",
    grid_step: float | None = None,
    normalise: bool = True,
) -> list[Curve]:
    """One Curve per group on a grid shared by all groups, normalised over all groups and seeds."""
    if x_key not in X_AXES:
        raise UserError(f"x axis {x_key!r} is not one of {', '.join(X_AXES)}")
    per_group = [[run_series(r, metric, x_key) for r in g.runs] for g in groups]
    flat = [s for ss in per_group for s in ss]
    if not flat:
        raise UserError(f"no runs hold metric {metric!r}")
    step = (
        grid_step if grid_step is not None else default_grid_step(x_key, [s[0][-1] - s[0][0] for s in flat])
    )
    grid = make_grid(flat, step)
    interp = [np.stack([interpolate(x, y, grid) for x, y in ss]) for ss in per_group]
    finite = np.concatenate([v[np.isfinite(v)] for v in interp])
    if finite.size == 0:
        raise UserError(f"metric {metric!r}: no run covers a point of the grid (grid step {step})")
    lo, hi = float(finite.min()), float(finite.max())
    out = []
    for g, vals in zip(groups, interp):
        if normalise:
            # A constant metric has no range: it maps to 0 rather than dividing by zero.
            vals = (vals - lo) / (hi - lo) if hi > lo else np.where(np.isfinite(vals), 0.0, np.nan)
        mean, std, n = _stats(vals)
        out.append(Curve(g.label, metric, x_key, grid, vals, mean, std, n, normalise, (lo, hi)))
    return out


def write_csv(all_curves: list[Curve], path: Path) -> Path:
    """CSV `group, metric, x, mean, std, n`: one row per group, metric and covered grid point."""
    path = Path(path)
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["group", "metric", "x", "mean", "std", "n"])
        for c in all_curves:
            for x, m, s, n in zip(c.x, c.mean, c.std, c.n):
                if n > 0:
                    w.writerow([c.group, c.metric, repr(float(x)), repr(float(m)), repr(float(s)), int(n)])
    return path

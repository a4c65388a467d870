"""Statistics beyond the paper, with rliable's definitions on scipy: IQM, bootstrap CIs, P(X>Y)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import stats

from ampbench.analysis.runs import Run
from ampbench.core.errors import UserError


def iqm(scores: np.ndarray, axis: int | None = None) -> np.ndarray:
    """Interquartile mean: the 25 % trimmed mean (rliable's IQM)."""
    return stats.trim_mean(scores, 0.25, axis=axis)


@dataclass
class Estimate:
    """A point estimate and its bootstrap interval (NaN when too few runs to resample)."""

    value: float
    low: float
    high: float
    n: int


def _iqm_of_strata(*strata: np.ndarray, axis: int = -1) -> np.ndarray:
    """IQM of all strata pooled (runs of every stratum together, as rliable pools tasks)."""
    return iqm(np.concatenate(strata, axis=axis), axis=axis)


def iqm_ci(
    strata: list[np.ndarray] | np.ndarray, confidence: float = 0.95, n_resamples: int = 2000, seed: int = 0
) -> Estimate:
    """IQM with a stratified percentile bootstrap: runs are resampled within each stratum."""
    strata = [np.asarray(s, dtype=float) for s in (strata if isinstance(strata, list) else [strata])]
    value = float(_iqm_of_strata(*strata))
    n = sum(s.size for s in strata)
    if min(s.size for s in strata) < 2:
        return Estimate(value, np.nan, np.nan, n)
    return _percentile_bootstrap(tuple(strata), _iqm_of_strata, value, n, confidence, n_resamples, seed)


def _percentile_bootstrap(
    samples: tuple, statistic, value: float, n: int, confidence: float, n_resamples: int, seed: int
) -> Estimate:
    """`value` with scipy's percentile-bootstrap CI of `statistic`, each sample resampled on its own."""
    # scipy resamples each sample independently when paired=False: that is the stratification.
    res = stats.bootstrap(
        samples,
        statistic,
        n_resamples=n_resamples,
        confidence_level=confidence,
        method="percentile",
        vectorized=True,
        random_state=np.random.default_rng(seed),
    )
    return Estimate(value, float(res.confidence_interval.low), float(res.confidence_interval.high), n)


def _prob_improvement(x: np.ndarray, y: np.ndarray, axis: int = -1) -> np.ndarray:
    """P(X > Y) + 0.5 P(X = Y) over all pairs (the Mann-Whitney U statistic over n*m)."""
    x = np.moveaxis(np.asarray(x), axis, -1)[..., :, None]
    y = np.moveaxis(np.asarray(y), axis, -1)[..., None, :]
    return ((x > y) + 0.5 * (x == y)).mean(axis=(-2, -1))


def probability_of_improvement(
    x: np.ndarray, y: np.ndarray, confidence: float = 0.95, n_resamples: int = 2000, seed: int = 0
) -> Estimate:
    """P(a run of X beats a run of Y), with a bootstrap resampling each group's runs separately."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    if x.size == 0 or y.size == 0:
        raise UserError("probability of improvement needs runs in both groups")
    value = float(_prob_improvement(x, y))
    if min(x.size, y.size) < 2:
        return Estimate(value, np.nan, np.nan, x.size + y.size)
    return _percentile_bootstrap(
        (x, y), _prob_improvement, value, x.size + y.size, confidence, n_resamples, seed
    )


def final_score(run: Run, metric: str, last_n: int = 5) -> float:
    """A run's final performance: the mean of its last `last_n` logged values of the metric."""
    y = run.column(metric)
    y = y[np.isfinite(y)]
    if y.size == 0:
        raise UserError(f"run {run.name}: metric {metric!r} has no logged values")
    return float(y[-last_n:].mean())


def time_to_threshold(
    run: Run, metric: str, threshold: float, x_keys: tuple[str, ...] = ("step", "wall_time")
) -> dict[str, float]:
    """First crossing of `threshold` (linear between logged rows), on each x axis; NaN if never."""
    y = run.column(metric)
    xs = {k: run.column(k) for k in x_keys if k in run.metrics.columns}
    ok = np.isfinite(y)
    for v in xs.values():
        ok &= np.isfinite(v)
    y = y[ok]
    xs = {k: v[ok] for k, v in xs.items()}
    out = {k: np.nan for k in x_keys}
    hit = np.flatnonzero(y >= threshold)
    if hit.size == 0:
        return out
    i = int(hit[0])
    if i == 0:
        return {k: (float(xs[k][0]) if k in xs else np.nan) for k in x_keys}
    # Fraction of the way from row i-1 to row i where the linear interpolant meets the threshold.
    frac = (threshold - y[i - 1]) / (y[i] - y[i - 1])
    for k, v in xs.items():
        out[k] = float(v[i - 1] + frac * (v[i] - v[i - 1]))
    return out

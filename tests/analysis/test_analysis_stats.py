"""IQM, stratified bootstrap intervals, probability of improvement, time to threshold."""

import numpy as np
import pytest
from scipy import stats

from tests.analysis._analysis_fixtures import config, metric_rows, write_run
from ampbench.analysis.runs import load_runs
from ampbench.analysis.stats import final_score, iqm, iqm_ci, probability_of_improvement, time_to_threshold


def test_iqm_is_the_25_percent_trimmed_mean():
    x = np.array([10.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, -20.0])
    # Sorted: -20 1 2 3 4 5 6 10; dropping 2 from each end leaves 2 3 4 5.
    assert iqm(x) == pytest.approx(3.5)
    assert iqm(x) == pytest.approx(stats.trim_mean(x, 0.25))


def test_iqm_ci_matches_direct_scipy_bootstrap():
    x = np.array([0.1, 0.4, 0.35, 0.8, 0.55, 0.6, 0.2, 0.9])
    est = iqm_ci(x, confidence=0.95, n_resamples=3000, seed=7)
    ref = stats.bootstrap(
        (x,),
        lambda s, axis: stats.trim_mean(s, 0.25, axis=axis),
        n_resamples=3000,
        confidence_level=0.95,
        method="percentile",
        vectorized=True,
        random_state=np.random.default_rng(7),
    )
    assert est.value == pytest.approx(stats.trim_mean(x, 0.25))
    assert est.low == pytest.approx(ref.confidence_interval.low)
    assert est.high == pytest.approx(ref.confidence_interval.high)
    assert est.low < est.value < est.high


def test_stratified_bootstrap_resamples_within_strata():
    a = np.array([0.0, 0.1, 0.2, 0.1])
    b = np.array([1.0, 0.9, 1.1, 1.0, 0.95])
    est = iqm_ci([a, b], n_resamples=2000, seed=3)
    assert est.value == pytest.approx(stats.trim_mean(np.r_[a, b], 0.25))
    # Every resample keeps 4 runs from a and 5 from b; rebuild the same resamples by hand.
    rng = np.random.default_rng(3)
    ref = stats.bootstrap(
        (a, b),
        lambda x, y, axis: stats.trim_mean(np.concatenate([x, y], axis), 0.25, axis=axis),
        n_resamples=2000,
        method="percentile",
        vectorized=True,
        random_state=rng,
    )
    assert (est.low, est.high) == pytest.approx((ref.confidence_interval.low, ref.confidence_interval.high))
    # An independent stratified bootstrap by hand (numpy): resample 4 from a and 5 from b.
    rng = np.random.default_rng(11)
    boots = [stats.trim_mean(np.r_[rng.choice(a, a.size), rng.choice(b, b.size)], 0.25) for _ in range(4000)]
    lo, hi = np.percentile(boots, [2.5, 97.5])
    assert est.low == pytest.approx(lo, abs=0.03) and est.high == pytest.approx(hi, abs=0.03)
    # Unstratified resampling of the pooled 9 runs would mix 0..9 runs of b and spread far wider.
    pooled = np.r_[a, b]
    wide = [stats.trim_mean(rng.choice(pooled, pooled.size), 0.25) for _ in range(4000)]
    assert np.percentile(wide, 97.5) - np.percentile(wide, 2.5) > 1.5 * (hi - lo)


def test_single_run_has_no_interval():
    est = iqm_ci(np.array([0.5]))
    assert est.value == 0.5 and np.isnan(est.low) and np.isnan(est.high) and est.n == 1


def test_probability_of_improvement_constructed_case():
    x = np.array([3.0, 5.0, 7.0])
    y = np.array([1.0, 5.0, 6.0, 8.0])
    # Pairs (3 x 4 = 12): 3 beats 1; 5 beats 1 and ties 5; 7 beats 1, 5, 6. -> (1 + 1.5 + 3) / 12.
    est = probability_of_improvement(x, y, n_resamples=1000, seed=0)
    assert est.value == pytest.approx(5.5 / 12)
    assert est.value == pytest.approx(stats.mannwhitneyu(x, y).statistic / 12)
    assert 0.0 <= est.low <= est.value <= est.high <= 1.0
    assert probability_of_improvement(np.array([2.0, 3.0]), np.array([0.0, 1.0])).value == 1.0
    assert probability_of_improvement(np.array([1.0]), np.array([1.0])).value == 0.5


def test_final_score_and_time_to_threshold(tmp_path):
    steps = np.array([0, 100, 200, 300, 400])
    y = np.array([0.0, 0.2, 0.6, 0.5, 1.0])
    write_run(tmp_path / "e", "r", config("sac_amp"), metric_rows(steps, task_reward=y))
    (run,), _ = load_runs([tmp_path / "e"])
    assert final_score(run, "task_reward", last_n=2) == pytest.approx(0.75)
    t = time_to_threshold(run, "task_reward", 0.5)
    # Crosses 0.5 between rows 1 and 2: 100 + (0.5 - 0.2) / 0.4 * 100 = 175 steps; wall = step * 0.01.
    assert t["step"] == pytest.approx(175.0) and t["wall_time"] == pytest.approx(1.75)
    assert np.isnan(time_to_threshold(run, "task_reward", 2.0)["step"])
    assert time_to_threshold(run, "task_reward", -1.0)["step"] == 0.0

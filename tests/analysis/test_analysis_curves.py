"""Curve metric: interpolation, global normalisation, mean/std across seeds, CSV export."""

import csv

import numpy as np
import pytest

from tests.analysis._analysis_fixtures import config, metric_rows, write_run
from ampbench.analysis.curves import curves, write_csv
from ampbench.analysis.runs import group_runs, load_runs
from ampbench.core.errors import UserError


@pytest.fixture
def experiment(tmp_path):
    """Two algos x 2 seeds; seeds log at different steps and the PPO seeds are shorter."""
    exp = tmp_path / "exp"
    s0 = np.array([0, 150, 320, 450])
    write_run(
        exp, "sac_s0", config("sac_amp", seed=0), metric_rows(s0, task_reward=np.array([0.0, 3.0, 5.0, 6.0]))
    )
    s1 = np.array([0, 100, 250, 400, 500])
    write_run(
        exp,
        "sac_s1",
        config("sac_amp", seed=1),
        metric_rows(s1, task_reward=np.array([1.0, 2.0, 4.0, 8.0, 9.0])),
    )
    write_run(
        exp,
        "ppo_s0",
        config("ppo_amp", seed=0),
        metric_rows(np.array([0, 200, 300]), task_reward=np.array([-1.0, 0.0, 2.0])),
    )
    write_run(
        exp,
        "ppo_s1",
        config("ppo_amp", seed=1),
        metric_rows(np.array([50, 250]), task_reward=np.array([0.0, 1.0])),
    )
    return exp


def test_interpolation_normalisation_mean_std(experiment):
    runs, _ = load_runs([experiment])
    groups, keys = group_runs(runs)
    assert keys == ["algo.name"]
    assert [g.label for g in groups] == ["ppo_amp", "sac_amp"]
    ppo, sac = curves(groups, "task_reward", "step", grid_step=100)
    grid = np.arange(0, 501, 100.0)
    np.testing.assert_array_equal(sac.x, grid)
    # By hand: each seed on the grid, NaN outside its range.
    sac0 = np.interp(grid, [0, 150, 320, 450], [0, 3, 5, 6])
    sac0[grid > 450] = np.nan
    sac1 = np.interp(grid, [0, 100, 250, 400, 500], [1, 2, 4, 8, 9])
    ppo0 = np.interp(grid, [0, 200, 300], [-1, 0, 2])
    ppo0[grid > 300] = np.nan
    ppo1 = np.interp(grid, [50, 250], [0, 1])
    ppo1[(grid < 50) | (grid > 250)] = np.nan
    allv = np.concatenate([sac0, sac1, ppo0, ppo1])
    lo, hi = np.nanmin(allv), np.nanmax(allv)
    assert (lo, hi) == (-1.0, 9.0)

    def norm(v):
        return (v - lo) / (hi - lo)

    s = np.stack([norm(sac0), norm(sac1)])
    np.testing.assert_allclose(sac.mean, np.nanmean(s, axis=0))
    np.testing.assert_allclose(sac.std, np.nanstd(s, axis=0, ddof=0))
    np.testing.assert_array_equal(sac.n, [2, 2, 2, 2, 2, 1])
    p = np.stack([norm(ppo0), norm(ppo1)])
    np.testing.assert_array_equal(ppo.n, [1, 2, 2, 1, 0, 0])
    np.testing.assert_allclose(ppo.mean[:4], np.nanmean(p[:, :4], axis=0))
    np.testing.assert_allclose(ppo.std[:4], np.nanstd(p[:, :4], axis=0))
    assert np.isnan(ppo.mean[4:]).all()
    # Grid point 100 of sac by hand: seed0 = 2.0, seed1 = 2.0 -> normalised 0.3, std 0.
    assert sac.mean[1] == pytest.approx(0.3) and sac.std[1] == pytest.approx(0.0)


def test_csv_export(experiment, tmp_path):
    groups, _ = group_runs(load_runs([experiment])[0])
    cs = curves(groups, "task_reward", grid_step=100)
    path = write_csv(cs, tmp_path / "curves.csv")
    rows = list(csv.DictReader(path.open()))
    assert list(rows[0]) == ["group", "metric", "x", "mean", "std", "n"]
    assert len(rows) == 6 + 4  # sac covers 6 grid points, ppo 4
    sac = [r for r in rows if r["group"] == "sac_amp"]
    assert float(sac[-1]["x"]) == 500 and int(sac[-1]["n"]) == 1
    assert float(sac[-1]["mean"]) == pytest.approx(1.0) and float(sac[-1]["std"]) == 0.0


def test_single_seed_and_raw_values(tmp_path):
    exp = tmp_path / "one"
    write_run(exp, "r", config("sac_amp"), metric_rows(np.array([0, 250]), disc_reward=np.array([2.0, 4.0])))
    groups, keys = group_runs(load_runs([exp])[0])
    assert keys == [] and groups[0].label == "all runs"
    (c,) = curves(groups, "disc_reward", grid_step=50, normalise=False)
    np.testing.assert_allclose(c.x, [0, 50, 100, 150, 200, 250])
    np.testing.assert_allclose(c.mean, np.interp(c.x, [0, 250], [2, 4]))
    np.testing.assert_array_equal(c.std, 0.0)
    np.testing.assert_array_equal(c.n, 1)


def test_other_x_axes(experiment):
    groups, _ = group_runs(load_runs([experiment])[0])
    # wall_time = step * 0.01: a 1 s grid equals the 100-step grid.
    by_time = curves(groups, "task_reward", "wall_time", grid_step=1.0)
    by_step = curves(groups, "task_reward", "step", grid_step=100)
    np.testing.assert_allclose(by_time[1].mean, by_step[1].mean)
    np.testing.assert_allclose(by_time[1].x, by_step[1].x * 0.01)
    with pytest.raises(UserError, match="episodes"):
        curves(groups, "task_reward", "episodes")


def test_missing_metric_names_run(experiment):
    groups, _ = group_runs(load_runs([experiment])[0])
    with pytest.raises(UserError, match=r"run exp/ppo_s0: metric 'disc_reward'"):
        curves(groups, "disc_reward")


def test_grouping_labels_skip_keys_implied_by_names(tmp_path):
    exp = tmp_path / "exp"
    rows = metric_rows(np.array([0, 100]), task_reward=np.array([0.0, 1.0]))
    # SAC and PPO configs differ in algo-specific keys; two SAC learning rates are a real split.
    for seed in (0, 1):
        write_run(exp, f"sac_lr1_s{seed}", {**config("sac_amp", seed=seed, lr=1e-3), "tau": 0.05}, rows)
        write_run(exp, f"sac_lr3_s{seed}", {**config("sac_amp", seed=seed, lr=3e-4), "tau": 0.05}, rows)
        write_run(exp, f"ppo_s{seed}", {**config("ppo_amp", seed=seed, lr=1e-3), "clip": 0.2}, rows)
    groups, keys = group_runs(load_runs([exp])[0])
    assert keys == ["algo.lr", "algo.name", "clip", "tau"]
    assert [g.label for g in groups] == [
        "ppo_amp · algo.lr=0.001",
        "sac_amp · algo.lr=0.0003",
        "sac_amp · algo.lr=0.001",
    ]
    assert [len(g.runs) for g in groups] == [2, 2, 2]
    assert [r.seed for r in groups[1].runs] == [0, 1]

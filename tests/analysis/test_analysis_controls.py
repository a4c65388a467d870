"""A study's learner against its control arm, seed by seed, and arm names as group labels."""

import numpy as np

from ampbench.analysis.report import build_report
from ampbench.analysis.runs import group_runs, load_runs
from ampbench.analysis.stats_controls import controls_markdown, tail_mean
from tests.analysis._analysis_fixtures import config, metric_rows, write_run

STEPS = np.arange(1, 11) * 10.0  # env_steps 640 .. 6400: the last 20 % are the rows >= 5120 (steps 80-100)


def _arm_run(root, arm, seed, style, control_of=None):
    cfg = {
        **config("sac_amp", seed=seed),
        "tags": {"arm": arm, **({"control_of": control_of} if control_of else {})},
        "experiment": f"studies/s/flat/{arm}",
    }
    rows = metric_rows(
        STEPS,
        style_score=np.asarray(style, float),
        tracking_ratio=np.full(10, 0.5),
        disc_reward=np.zeros(10),
        task_reward=np.zeros(10),
    )
    return write_run(root / arm, f"seed={seed}", cfg, rows)


def _groups(tmp_path):
    learner_style = {0: np.linspace(0.0, 0.9, 10), 1: np.linspace(0.0, 0.9, 10), 2: np.full(10, 0.1)}
    for seed, style in learner_style.items():
        _arm_run(tmp_path, "sac_amp", seed, style)
        _arm_run(tmp_path, "sac_amp_frozen", seed, np.full(10, 0.3), control_of="sac_amp")
    runs, _ = load_runs([tmp_path / "sac_amp", tmp_path / "sac_amp_frozen"])
    return group_runs(runs)[0]


def test_tail_mean_is_the_last_fifth_of_env_steps(tmp_path):
    run = load_runs([_arm_run(tmp_path, "a", 0, np.arange(10.0))])[0][0]
    assert tail_mean(run, "style_score") == np.mean([7.0, 8.0, 9.0])  # rows at 5120, 5760, 6400 env steps


def test_learner_against_control_seed_by_seed(tmp_path):
    groups = _groups(tmp_path)
    assert sorted(g.label for g in groups) == ["sac_amp", "sac_amp_frozen"]  # the arm names, not key=value
    md = controls_markdown(groups)
    # seeds 0, 1: mean(0.7, 0.8, 0.9) = 0.8 > 0.3; seed 2: 0.1 < 0.3; tracking equal (0.5 = 0.5): not above
    assert "| 0 | 0.8 vs 0.3 (above) | 0.5 vs 0.5 (NOT above) |" in md
    assert "| 2 | 0.1 vs 0.3 (NOT above) |" in md
    assert "style_score: above control for 2/3 seeds (not visible on every seed)" in md
    assert "tracking_ratio: above control for 0/3 seeds" in md
    html = build_report(
        [tmp_path / "sac_amp", tmp_path / "sac_amp_frozen"], tmp_path / "out", snapshots=False
    )
    assert "Learner against its control" in html.read_text()


def test_no_control_arm_no_section(tmp_path):
    _arm_run(tmp_path, "sac_amp", 0, np.full(10, 0.5))
    runs, _ = load_runs([tmp_path / "sac_amp"])
    assert controls_markdown(group_runs(runs)[0]) == ""

"""The report's summary: IQM/CI per learner, P(SAC > PPO) with the exact Mann-Whitney p, verdicts."""

import numpy as np

from ampbench.analysis.config import AnalysisConfig
from ampbench.analysis.report import build_report, config_table
from ampbench.analysis.runs import group_runs, load_runs
from ampbench.analysis.stats import Estimate
from ampbench.analysis.stats_summary import fmt_ci, mann_whitney_p, summary_markdown
from tests.analysis._analysis_fixtures import config, metric_rows, write_run

STEPS = np.arange(1, 11) * 10.0


def _study(tmp_path, sac_finals, ppo_finals):
    for algo, finals in (("sac_amp", sac_finals), ("ppo_amp", ppo_finals)):
        for seed, v in enumerate(finals):
            rows = metric_rows(
                STEPS,
                disc_reward=np.full(10, float(v)),
                task_reward=np.full(10, 1.0),
                tracking_ratio=np.linspace(0.0, 0.9, 10),
                style_score=np.full(10, 0.6),
            )
            write_run(tmp_path / algo, f"seed={seed}", config(algo, seed=seed), rows)
    runs, _ = load_runs([tmp_path / "sac_amp", tmp_path / "ppo_amp"])
    return group_runs(runs)[0]


def test_exact_mann_whitney_and_degenerate_ci_are_named():
    # 3 vs 3 fully separated: 2 of the C(6,3) = 20 orderings are as extreme (two-sided): p = 0.1
    assert mann_whitney_p(np.array([3.0, 4, 5]), np.array([0.0, 1, 2])) == 0.1
    # 5 vs 5 fully separated: 2 / C(10,5) = 2 / 252
    assert abs(mann_whitney_p(np.arange(5) + 5.0, np.arange(5.0)) - 2 / 252) < 1e-12
    assert "degenerate" in fmt_ci(Estimate(1.0, 1.0, 1.0, 6))
    assert fmt_ci(Estimate(0.5, 0.2, 0.8, 6), 2) == "0.5 [0.2, 0.8]"


def test_summary_verdicts_follow_the_numbers(tmp_path):
    cfg = AnalysisConfig(n_resamples=500)
    few = summary_markdown(_study(tmp_path / "few", [3, 4, 5], [0, 1, 2]), cfg, "flat")
    # every SAC seed beats every PPO seed: P = 1 with a collapsed CI, p = 0.1, not resolved at 3 seeds
    assert "| disc_reward | 1 [1, 1] (degenerate" in few and "| 0.1 |" in few
    assert 'Claim "AMP+SAC ≥ AMP+PPO on discriminator (style) reward" (flat): not resolved' in few
    assert "smallest exact p-value is 0.1" in few
    # IQM of [3, 4, 5] is 4 (the 25 % trim removes nothing of 3 values)
    assert "| sac_amp | 3 | 1 [1, 1] (degenerate: every resample gives the same value) | 4 [" in few
    many = summary_markdown(_study(tmp_path / "many", [5, 6, 7, 8, 9], [0, 1, 2, 3, 4]), cfg, "flat")
    assert 'discriminator (style) reward" (flat): supported, SAC higher' in many and "p = 0.00794" in many
    worse = summary_markdown(_study(tmp_path / "worse", [0, 1, 2, 3, 4], [5, 6, 7, 8, 9]), cfg, "wave")
    assert "(wave): contradicted, PPO higher" in worse
    # task reward is equal everywhere: P = 0.5, p = 1
    assert 'on task reward" (flat): not resolved' in many
    # tracking crosses 0.8 between rows 9 (0.8) ... linspace(0, 0.9, 10)[8] = 0.8: at env_steps 90 * 64
    assert "5/5, 5.76e+03," in many


def test_report_opens_with_the_summary_and_folds_partial_config_keys(tmp_path):
    groups = _study(tmp_path / "r", [3, 4, 5], [0, 1, 2])
    groups[0].values["algo.epochs"] = 5  # a key only one learner has
    groups[1].values["algo.epochs"] = "<absent>"
    table = config_table(groups, ["algo.name", "algo.epochs"])
    assert [r["key"] for r in table["rows"]][0] == "algo.name"
    assert table["rows"][-1]["key"].startswith("1 more keys set in some groups only (folded): algo.epochs")
    html = build_report(
        [tmp_path / "r" / "sac_amp", tmp_path / "r" / "ppo_amp"],
        tmp_path / "out",
        cfg=AnalysisConfig(n_resamples=200),
        snapshots=False,
    )
    md = (html.parent / "report.md").read_text()
    assert md.index("## Summary (flat)") < md.index("## Groups and the configs")
    assert "mean ± std over 3 seeds (0, 1, 2) per group; terrain flat" in md
    assert '<h2 id="summary-flat">Summary (flat)</h2>' in html.read_text()  # with its TOC anchor


def test_a_control_arm_is_not_a_learner_of_the_comparison(tmp_path):
    from ampbench.analysis.stats_summary import learner_of

    groups = _study(tmp_path, [3, 4, 5], [0, 1, 2])
    assert {learner_of(g) for g in groups} == {"sac", "ppo"}
    for r in groups[0].runs:
        r.flat["tags.control_of"] = "sac_amp"
    assert learner_of(groups[0]) is None


def test_a_learner_with_a_missing_seed_is_named_with_its_own_seeds(tmp_path):
    """The H100 study of 2026-12-22 had 4 AMP+SAC seeds and 5 AMP+PPO: no title may say 5 for both."""
    groups = _study(tmp_path, [3, 4, 5, 6], [0, 1, 2, 3, 4])
    md = summary_markdown(groups, AnalysisConfig(n_resamples=200), "flat")
    assert "Seeds: each group's seeds: " in md
    assert "sac_amp 4 seeds (0, 1, 2, 3)" in md and "ppo_amp 5 seeds (0, 1, 2, 3, 4)" in md
    assert "4 vs 5 seeds" in md

"""The summary a comparison report opens with: AMP+SAC against AMP+PPO, per metric and claim.

Per learner: the IQM of each seed's final value with a 95 % stratified-bootstrap CI over seeds;
P(SAC > PPO) with its bootstrap CI and the exact Mann-Whitney U p-value beside it (the
percentile bootstrap of P(X > Y) collapses to [1, 1] whenever every SAC seed beats every PPO
seed, at any number of seeds: the p-value says how much that means); env steps and wall time
to the named thresholds; one sentence per claim of the paper with the verdict the numbers allow.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import stats

from ampbench.analysis.config import AnalysisConfig
from ampbench.analysis.runs import Group, seeds_per_group
from ampbench.analysis.stats import (
    Estimate,
    final_score,
    iqm_ci,
    probability_of_improvement,
    time_to_threshold,
)

SUMMARY_METRICS = ("task_reward", "disc_reward", "style_score", "tracking_ratio")
# Thresholds of "learned": tracking >= 0.8 of the commanded velocity's reward, style >= 0.5
# (the discriminator's score of the policy halfway between policy-like 0 and expert-like 1).
THRESHOLDS = {"tracking_ratio": 0.8, "style_score": 0.5}
CLAIMS = (("disc_reward", "discriminator (style) reward"), ("task_reward", "task reward"))
ALPHA = 0.05


@dataclass
class Comparison:
    metric: str
    poi: Estimate
    p_value: float
    n_sac: int
    n_ppo: int


def learner_of(group: Group) -> str | None:
    """sac or ppo when every run of the group trained that learner family."""
    if any(r.flat.get("tags.control_of") for r in group.runs):
        return None  # a study's control arm (e.g. a frozen policy) is not a learner
    names = {str(r.flat.get("algo.name", "")) for r in group.runs}
    for family in ("sac", "ppo"):
        if names and all(n.startswith(family) for n in names):
            return family
    return None


def fmt_ci(e: Estimate, digits: int = 3) -> str:
    if not np.isfinite(e.low):
        return f"{e.value:.{digits}g} (one run: no CI)"
    ci = f"{e.value:.{digits}g} [{e.low:.{digits}g}, {e.high:.{digits}g}]"
    return ci + " (degenerate: every resample gives the same value)" if e.low == e.high else ci


def mann_whitney_p(x: np.ndarray, y: np.ndarray) -> float:
    """Two-sided exact Mann-Whitney U p-value (NaN with fewer than one run a side)."""
    if len(x) == 0 or len(y) == 0:
        return float("nan")
    if np.all(np.concatenate([x, y]) == x[0]):
        return 1.0
    return float(stats.mannwhitneyu(x, y, alternative="two-sided", method="exact").pvalue)


def compare(metric: str, sac: Group, ppo: Group, cfg: AnalysisConfig) -> Comparison:
    x = np.array([final_score(r, metric, cfg.final_last_n) for r in sac.runs])
    y = np.array([final_score(r, metric, cfg.final_last_n) for r in ppo.runs])
    poi = probability_of_improvement(x, y, cfg.confidence, cfg.n_resamples, cfg.bootstrap_seed)
    return Comparison(metric, poi, mann_whitney_p(x, y), len(x), len(y))


def verdict(c: Comparison, what: str, stage: str) -> str:
    """One sentence: the paper's claim "AMP+SAC >= AMP+PPO on <what>" against these runs."""
    nums = (
        f"P(SAC > PPO) = {fmt_ci(c.poi, 2)}, exact Mann-Whitney p = {c.p_value:.3g}, "
        f"{c.n_sac} vs {c.n_ppo} seeds"
    )
    claim = f'Claim "AMP+SAC ≥ AMP+PPO on {what}" ({stage}): '
    if c.p_value < ALPHA and c.poi.value > 0.5:
        return claim + f"supported, SAC higher ({nums})."
    if c.p_value < ALPHA and c.poi.value < 0.5:
        return claim + f"contradicted, PPO higher ({nums})."
    return claim + (
        f"not resolved: no difference at α = {ALPHA} ({nums}); with so few seeds the "
        "smallest exact p-value is " + f"{_min_p(c.n_sac, c.n_ppo):.3g}."
    )


def _min_p(n: int, m: int) -> float:
    """The smallest two-sided exact Mann-Whitney p-value n vs m runs can give (full separation)."""
    if n == 0 or m == 0:
        return float("nan")
    return float(
        stats.mannwhitneyu(np.arange(n) + m, np.arange(m), alternative="two-sided", method="exact").pvalue
    )


def _reach(group: Group, metric: str, thr: float) -> tuple[str, str, str]:
    """(reached k/n, median env steps, median wall seconds) to the first time metric >= thr."""
    hits = [
        time_to_threshold(r, metric, thr, ("env_steps", "wall_time"))
        for r in group.runs
        if metric in r.metrics.columns
    ]
    steps = np.array([h["env_steps"] for h in hits], dtype=float)
    walls = np.array([h["wall_time"] for h in hits], dtype=float)
    ok = np.isfinite(steps)
    med = lambda v: f"{np.median(v[np.isfinite(v)]):.3g}" if np.isfinite(v).any() else "–"  # noqa: E731
    return f"{int(ok.sum())}/{len(group.runs)}", med(steps), med(walls)


def summary_markdown(groups: list[Group], cfg: AnalysisConfig, stage: str) -> str:
    """The summary section (Markdown); empty when the groups are not one SAC and one PPO learner."""
    metrics = [m for m in SUMMARY_METRICS if all(m in r.metrics.columns for g in groups for r in g.runs)]
    if not metrics:
        return ""
    lines = [
        f"## Summary ({stage})",
        "",
        f"Final value = mean of each run's last {cfg.final_last_n} logged rows; IQM over seeds with a "
        f"{cfg.confidence:.0%} stratified-bootstrap CI ({cfg.n_resamples} resamples). "
        f"Seeds: {seeds_per_group(groups)}.",
        "",
        "| group | runs | " + " | ".join(metrics) + " |",
        "|---|---|" + "---|" * len(metrics),
    ]
    for g in groups:
        cells = [
            fmt_ci(
                iqm_ci(
                    np.array([final_score(r, m, cfg.final_last_n) for r in g.runs]),
                    cfg.confidence,
                    cfg.n_resamples,
                    cfg.bootstrap_seed,
                )
            )
            for m in metrics
        ]
        lines.append(f"| {g.label} | {len(g.runs)} | " + " | ".join(cells) + " |")
    reach = [(m, t) for m, t in THRESHOLDS.items() if m in metrics]
    if reach:
        lines += [
            "",
            "Time to threshold (first logged row at or above it; median over the seeds that reached it):",
            "",
            "| group | " + " | ".join(f"{m} ≥ {t}: reached, env steps, wall s" for m, t in reach) + " |",
            "|---|" + "---|" * len(reach),
        ]
        for g in groups:
            lines.append(f"| {g.label} | " + " | ".join(", ".join(_reach(g, m, t)) for m, t in reach) + " |")
    by = {learner_of(g): g for g in groups}
    sac, ppo = by.get("sac"), by.get("ppo")
    if (
        sac is not None
        and ppo is not None
        and len([g for g in groups if learner_of(g) in ("sac", "ppo")]) == 2
    ):
        lines += ["", "| metric | P(SAC > PPO) [CI] | exact Mann-Whitney U p |", "|---|---|---|"]
        comps = {m: compare(m, sac, ppo, cfg) for m in metrics}
        lines += [f"| {m} | {fmt_ci(c.poi, 2)} | {c.p_value:.3g} |" for m, c in comps.items()]
        lines.append("")
        lines += [f"- {verdict(comps[m], what, stage)}" for m, what in CLAIMS if m in comps]
    return "\n".join(lines) + "\n"

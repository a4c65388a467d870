"""Learner against its control, seed by seed: is learning visible?

A study's control arm (``tags.control_of: <arm>``, e.g. a frozen policy: the actor stays as
initialised while the critic and discriminator learn) trains with the same seeds and budget as
the learner it controls. A score that a policy which never learns reaches as well (the tracking
ratio of a robot that stands still under small commands, a style score the discriminator gives
every policy) says nothing about learning; only the difference to the control does. This
section compares, for every seed both arms ran, the mean over the last ``tail`` fraction of each
run (in env steps) of the style score and the tracking ratio.
"""

from __future__ import annotations

import numpy as np

from ampbench.analysis.runs import Group, Run

CONTROL_METRICS = ("style_score", "tracking_ratio")
TAIL = 0.2  # the last 20 % of a run's env steps


def tail_mean(run: Run, metric: str, tail: float = TAIL) -> float:
    """Mean of `metric` over the rows in the last `tail` fraction of the run's env steps (NaN if none)."""
    x_key = "env_steps" if "env_steps" in run.metrics.columns else "step"
    x, y = run.column(x_key), run.column(metric)
    ok = np.isfinite(x) & np.isfinite(y)
    if not ok.any():
        return float("nan")
    x, y = x[ok], y[ok]
    return float(y[x >= x.max() * (1.0 - tail)].mean())


def _arm(group: Group, key: str) -> str | None:
    values = {str(r.flat.get(key)) for r in group.runs if r.flat.get(key) is not None}
    return values.pop() if len(values) == 1 else None


def control_pairs(groups: list[Group]) -> list[tuple[Group, Group]]:
    """(learner, control) for every control group whose `tags.control_of` names a learner group's arm."""
    by_arm = {
        _arm(g, "tags.arm"): g for g in groups if _arm(g, "tags.arm") and not _arm(g, "tags.control_of")
    }
    return [(by_arm[_arm(c, "tags.control_of")], c) for c in groups if _arm(c, "tags.control_of") in by_arm]


def _seed_rows(learner: Group, control: Group, metrics: list[str]) -> tuple[list[str], dict[str, int], int]:
    """Table rows for the seeds both groups ran, and per metric the number of seeds above control."""
    ctrl = {str(r.seed): r for r in control.runs}
    rows, above, n = [], {m: 0 for m in metrics}, 0
    for run in learner.runs:
        other = ctrl.get(str(run.seed))
        if other is None:
            continue
        n += 1
        cells = []
        for m in metrics:
            a, b = tail_mean(run, m), tail_mean(other, m)
            up = bool(a > b)
            above[m] += up
            cells.append(f"{a:.3g} vs {b:.3g} ({'above' if up else 'NOT above'})")
        rows.append(f"| {run.seed} | " + " | ".join(cells) + " |")
    return rows, above, n


def controls_markdown(groups: list[Group]) -> str:
    """The "learner against its control" section (Markdown); empty when the study has no control arm."""
    pairs = control_pairs(groups)
    metrics = [
        m
        for m in CONTROL_METRICS
        if pairs and all(m in r.metrics.columns for pair in pairs for g in pair for r in g.runs)
    ]
    if not pairs or not metrics:
        return ""
    lines = [
        "",
        "## Learner against its control",
        "",
        f"Mean over the last {TAIL:.0%} of each run's env steps, learner vs its control arm "
        "(same seed, same budget); learning is visible on a metric where the learner is above "
        "its control for every seed.",
        "",
    ]
    for learner, control in pairs:
        rows, above, n = _seed_rows(learner, control, metrics)
        lines += [
            f"**{learner.label}** against **{control.label}**:",
            "",
            "| seed | " + " | ".join(metrics) + " |",
            "|---|" + "---|" * len(metrics),
            *rows,
            "",
        ]
        verdicts = [
            f"{m}: above control for {above[m]}/{n} seeds"
            + (" (visible)" if n and above[m] == n else " (not visible on every seed)")
            for m in metrics
        ]
        lines += ["- " + "; ".join(verdicts) + ".", ""]
    return "\n".join(lines)

"""`ampbench report`: curves, statistics, gait analysis and sweep sensitivity into HTML + Markdown."""

from __future__ import annotations

import re
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from ampbench.analysis import figures
from ampbench.analysis.config import AnalysisConfig
from ampbench.analysis.curves import curves, write_csv
from ampbench.analysis.report_gait import gait_section
from ampbench.analysis.report_render import write_html, write_markdown
from ampbench.analysis.report_toc import nest_headings
from ampbench.analysis.runs import ABSENT, Group, Run, group_runs, load_runs, seeds_per_group
from ampbench.analysis.stats_controls import controls_markdown
from ampbench.analysis.stats_summary import fmt_ci, mann_whitney_p, summary_markdown
from ampbench.analysis.stats import final_score, iqm_ci, probability_of_improvement, time_to_threshold
from ampbench.core.errors import UserError

DEFAULT_METRICS = ("task_reward", "disc_reward", "terrain_level_mean")  # the last: wave runs only
RAW_METRICS = ("terrain_level_mean",)  # plotted in their own units (curriculum level), not normalised
TITLES = {
    "task_reward": "Task reward",
    "disc_reward": "Discriminator (style) reward",
    "terrain_level_mean": "Mean terrain-curriculum level",
    "eval_return": "Evaluation return",
    "episode_return": "Episode return",
}
MAX_POI_GROUPS = 8


def slugify(text: str) -> str:
    """A file-name-safe version of a group or metric name."""
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", text).strip("_") or "x"


def _has(run: Run, metric: str) -> bool:
    return metric in run.metrics.columns and np.isfinite(run.metrics[metric].to_numpy(float)).any()


def choose_metrics(
    groups: list[Group], requested: list[str] | None, notes: list[str]
) -> list[tuple[str, list[Group]]]:
    """Metrics to plot with the groups holding them; requested metrics must be in every run."""
    if requested:
        return [(m, groups) for m in requested]  # curves() names the run that lacks one
    out = []
    for m in DEFAULT_METRICS:
        have = [g for g in groups if all(_has(r, m) for r in g.runs)]
        if have:
            out.append((m, have))
            if len(have) < len(groups):
                notes.append(f"{m}: not logged by {', '.join(g.label for g in groups if g not in have)}")
    if not out:
        raise UserError("none of the runs logged task_reward or disc_reward: name metrics with --metric")
    return out


def _threshold(metric: str, groups: list[Group], cfg: AnalysisConfig) -> float:
    """The configured threshold, else `threshold_fraction` of the metric's global logged range."""
    if metric in cfg.thresholds:
        return float(cfg.thresholds[metric])
    vals = np.concatenate([r.column(metric) for g in groups for r in g.runs])
    vals = vals[np.isfinite(vals)]
    return float(vals.min() + cfg.threshold_fraction * (vals.max() - vals.min()))


def _fmt(x: float, digits: int = 3) -> str:
    return "–" if x is None or not np.isfinite(x) else f"{x:.{digits}g}"


def stats_table(metric: str, groups: list[Group], cfg: AnalysisConfig) -> tuple[list[dict], float, dict]:
    """Per group: IQM of final scores with its CI, and time to the threshold; plus P(improvement)."""
    thr = _threshold(metric, groups, cfg)
    rows, finals = [], {}
    for g in groups:
        scores = np.array([final_score(r, metric, cfg.final_last_n) for r in g.runs])
        finals[g.label] = scores
        est = iqm_ci(scores, cfg.confidence, cfg.n_resamples, cfg.bootstrap_seed)
        hits = [time_to_threshold(r, metric, thr) for r in g.runs]
        steps = np.array([h["step"] for h in hits])
        walls = np.array([h["wall_time"] for h in hits])
        ok = np.isfinite(steps)
        rows.append(
            {
                "group": g.label,
                "n": len(g.runs),
                "iqm": _fmt(est.value, 4),
                "ci": f"[{_fmt(est.low, 4)}, {_fmt(est.high, 4)}]" if np.isfinite(est.low) else "– (1 run)",
                "reached": f"{int(ok.sum())}/{len(g.runs)}",
                "steps": _fmt(float(np.median(steps[ok])), 4) if ok.any() else "–",
                "wall": _fmt(float(np.median(walls[np.isfinite(walls)])), 4)
                if np.isfinite(walls).any()
                else "–",
            }
        )
    poi = {"groups": [], "rows": []}
    labels = list(finals)
    if 1 < len(labels) <= MAX_POI_GROUPS:
        poi["groups"] = labels
        for a in labels:
            cells = []
            for b in labels:
                if a == b:
                    cells.append("–")
                    continue
                e = probability_of_improvement(
                    finals[a], finals[b], cfg.confidence, cfg.n_resamples, cfg.bootstrap_seed
                )
                cells.append(
                    f"{fmt_ci(e, 2)}; exact Mann-Whitney p = {mann_whitney_p(finals[a], finals[b]):.3g}"
                )
            poi["rows"].append({"group": a, "cells": cells})
    return rows, thr, poi


def config_table(groups: list[Group], keys: list[str]) -> dict:
    """The config values that differ between groups: one row per key set in every group, one
    column per group; keys that only some groups have (SAC's replay vs PPO's epochs) fold into
    one row naming them."""
    keys = sorted(keys, key=lambda k: (not k.endswith(".name"), k))  # the choices first, then details
    shared = [k for k in keys if all(g.values.get(k, ABSENT) != ABSENT for g in groups)]
    partial = [k for k in keys if k not in shared]
    rows = [{"key": k, "values": [str(g.values.get(k)) for g in groups]} for k in shared]
    if partial:
        rows.append(
            {
                "key": f"{len(partial)} more keys set in some groups only (folded): " + ", ".join(partial),
                "values": [
                    str(sum(g.values.get(k, ABSENT) != ABSENT for k in partial)) + " set" for g in groups
                ],
            }
        )
    return {
        "keys": keys,
        "groups": [g.label for g in groups],
        "n": [len(g.runs) for g in groups],
        "rows": rows,
    }


def terrain_label(runs: list[Run]) -> str:
    """The runs' terrain for captions: name, and the curriculum's levels where there is one."""
    parts = []
    for r in runs:
        name = str(r.flat.get("terrain.name", "?"))
        if r.flat.get("terrain.curriculum") and r.flat.get("terrain.levels"):
            name += f" (curriculum over levels 0-{int(r.flat['terrain.levels']) - 1})"
        if name not in parts:
            parts.append(name)
    return ", ".join(parts)


def runs_table(groups: list[Group]) -> list[dict]:
    """One row per run: group, seed, status and how far it got."""
    rows = []
    for g in groups:
        for r in g.runs:
            last = r.metrics.iloc[-1] if len(r.metrics) else {}
            rows.append(
                {
                    "name": r.name,
                    "group": g.label,
                    "seed": str(r.seed),
                    "status": r.meta.get("status", "unknown"),
                    "rows": len(r.metrics),
                    "step": _fmt(float(last.get("step", np.nan)), 6) if len(r.metrics) else "–",
                    "wall": _fmt(float(last.get("wall_time", np.nan)), 4) if len(r.metrics) else "–",
                    "eval": "yes" if r.eval_path else "no",
                }
            )
    return rows


def sweep_section(folder: Path) -> dict:
    """The sweeps' sensitivity output found in a sweep folder (PNGs and sensitivity.md)."""
    md = folder / "sensitivity.md"
    pngs = sorted(folder.glob("*.png"))
    # sensitivity.md's own headings (# Sensitivity, ## ...) go under the section's h2
    return {
        "folder": str(folder),
        "markdown": nest_headings(md.read_text(), 3) if md.is_file() else "",
        "figures": [{"title": sweep_caption(folder, p), "path": p} for p in pngs],
    }


SWEEP_PLOTS = {
    "importances": "parameter importances for the objective",
    "slice": "objective against each swept parameter, one point per trial",
    "parallel_coordinate": "each trial's parameters and objective as one line",
}


def sweep_caption(folder: Path, png: Path) -> str:
    """What a sweep figure plots, over how many seeds per trial, on which terrain (from sweep.yaml)."""
    import yaml

    what = SWEEP_PLOTS.get(png.stem, png.stem.replace("_", " "))
    try:
        plan = yaml.safe_load((folder / "sweep.yaml").read_text()) or {}
    except (OSError, yaml.YAMLError):
        plan = {}
    sweep = plan.get("sweep", plan) if isinstance(plan, dict) else {}
    seeds = sweep.get("seeds_per_trial") if isinstance(sweep, dict) else None
    terrain = (
        [
            o.split("=", 1)[1]
            for o in (plan.get("trial_overrides") or [])
            if isinstance(o, str) and o.startswith("terrain=")
        ]
        if isinstance(plan, dict)
        else []
    )
    return (
        f"Sweep {folder.name}: {what}; each trial's objective over "
        f"{seeds if seeds else 'its'} seed{'s' if seeds != 1 else ''}; terrain "
        f"{terrain[-1] if terrain else 'of the trial config (flat unless overridden; not recorded here)'}"
    )


def _curve_sections(
    metrics, cfg: AnalysisConfig, fig_dir: Path, out: Path, notes: list[str]
) -> tuple[list[dict], Path]:
    """A figure and a statistics table per metric, and curves.csv with every curve."""
    sections, everything = [], []
    for metric, groups in metrics:
        cs = curves(groups, metric, cfg.x, cfg.grid_step, cfg.normalise and metric not in RAW_METRICS)
        everything += cs
        if len(cs[0].x) < 5:
            notes.append(
                f"{metric}: only {len(cs[0].x)} grid points at this grid step; "
                "short runs need a finer --grid-step"
            )
        runs = [r for g in groups for r in g.runs]
        title = (
            f"{TITLES.get(metric, metric)}: mean ± std over {seeds_per_group(groups)}; "
            f"terrain {terrain_label(runs)}"
        )
        path = figures.plot_curves(cs, fig_dir / f"curve_{slugify(metric)}_{cfg.x}.png", title)
        rows, thr, poi = stats_table(metric, groups, cfg)
        sections.append(
            {
                "metric": metric,
                "title": title,
                "figure": {"title": title, "path": path},
                "rows": rows,
                "threshold": _fmt(thr, 4),
                "poi": poi,
                "x": cfg.x,
                "bounds": f"[{_fmt(cs[0].bounds[0], 4)}, {_fmt(cs[0].bounds[1], 4)}]",
            }
        )
    return sections, write_csv(everything, out / "curves.csv")


def build_report(
    folders: list[Path | str],
    out: Path | str,
    metrics: list[str] | None = None,
    cfg: AnalysisConfig | None = None,
    progress: bool = False,
    snapshots: bool = True,
) -> Path:
    """Write report.html, report.md, curves.csv and figures/ into `out`; returns the HTML path."""
    cfg = cfg or AnalysisConfig()
    out = Path(out)
    runs, sweeps = load_runs(folders, progress=progress)  # before creating --out: it may sit inside
    fig_dir = out / "figures"
    fig_dir.mkdir(parents=True, exist_ok=True)
    notes: list[str] = []
    ctx = {
        "title": "ampbench report",
        "folders": [str(f) for f in folders],
        "notes": notes,
        "generated": datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
        "cfg": cfg,
        "sweeps": [sweep_section(s) for s in sweeps],
        "metrics": [],
        "gait": [],
        "runs": [],
        "config": {"keys": [], "groups": [], "n": [], "rows": []},
        "csv": None,
        "summary": "",
    }
    unfinished = [
        f"{r.name} ({r.meta.get('status', 'no meta.json')})"
        for r in runs
        if r.meta.get("status") != "completed"
    ]
    if unfinished:
        notes.append("not completed, their curves stop where they stopped: " + ", ".join(unfinished))
    if runs:
        groups, keys = group_runs(runs, cfg.ignore_keys)
        ctx["runs"], ctx["config"] = runs_table(groups), config_table(groups, keys)
        ctx["summary"] = summary_markdown(groups, cfg, terrain_label(runs)) + controls_markdown(groups)
        ctx["metrics"], csv_path = _curve_sections(
            choose_metrics(groups, metrics, notes), cfg, fig_dir, out, notes
        )
        ctx["csv"] = csv_path.name
        todo = groups
        if progress:  # gait figures and snapshot rendering are the slow part of a report
            from rich.progress import track

            todo = track(groups, description="gait analysis", transient=True)
        ctx["gait"] = [gait_section(g, cfg, fig_dir, f"gait_{slugify(g.label)}", snapshots) for g in todo]
    write_markdown(ctx, out / "report.md")
    return write_html(ctx, out / "report.html")

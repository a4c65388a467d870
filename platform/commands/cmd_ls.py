"""`ampbench ls [experiment]`: a table of runs with status, steps and last metrics."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

NAME = "ls"
HELP = "list runs (status, steps, last metrics) of all experiments or of one"
_METRICS = ("task_reward", "disc_reward", "episode_return", "eval_return")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "experiment",
        nargs="?",
        default=None,
        help="experiment name or folder (default: every experiment under --runs-dir)",
    )
    p.add_argument("--runs-dir", type=Path, default=Path("runs"))


def find_runs(root: Path) -> list[Path]:
    """Run folders (holding meta.json) at or below ``root``."""
    if (root / "meta.json").exists():
        return [root]
    return sorted(p.parent for p in root.rglob("meta.json"))


def main(args: argparse.Namespace) -> int:
    from rich.console import Console
    from rich.table import Table

    from ampbench.core.errors import UserError
    from ampbench.core.runstore import RunStore

    root = args.runs_dir
    if args.experiment:
        root = Path(args.experiment) if Path(args.experiment).is_dir() else args.runs_dir / args.experiment
    if not root.is_dir():
        raise UserError(f"no experiment folder {root}")
    runs = find_runs(root)
    table = Table(title=f"runs under {root}")
    for col in ("run", "status", "algo", "terrain", "step", "env steps", *_METRICS, "updated"):
        table.add_column(col, justify="left" if col in ("run", "status", "algo", "terrain") else "right")
    per_experiment: dict[str, list[dict]] = {}
    for run in runs:
        store = RunStore(run)
        try:
            meta = store.meta()
        except UserError as e:  # one corrupt run must not hide the others
            print(f"ampbench: warning: skipped {run}: {e}", file=sys.stderr)
            continue
        try:
            rows = store.metrics()
        except UserError:
            rows = []
        last = rows[-1] if rows else {}
        per_experiment.setdefault(_experiment_of(run, root, meta), []).append(_last_scores(rows))
        updated = (
            (run / "metrics.csv").stat().st_mtime
            if (run / "metrics.csv").exists()
            else meta.get("start_time", 0)
        )
        algo, task = _algo_task(store)
        table.add_row(
            str(run.relative_to(root)) if run != root else run.name,
            _status(run, meta),
            algo,
            task,
            _fmt(last.get("step")),
            _fmt(last.get("env_steps")),
            *(_fmt(last.get(m)) for m in _METRICS),
            time.strftime("%Y-%m-%d %H:%M", time.localtime(updated)),
        )
    # piped output (scripts, tests) gets a wide table rather than rich's 80-column default
    Console(width=None if sys.stdout.isatty() else 200).print(table)
    if not runs:
        print(f"no runs under {root}")
    elif per_experiment:
        Console(width=None if sys.stdout.isatty() else 200).print(_experiment_table(per_experiment))
    return 0


_SCORES = ("tracking_ratio", "style_score")


def _last_scores(rows: list[dict]) -> dict[str, float]:
    """Each score's last logged (finite) value of one run."""
    import math

    out = {}
    for key in _SCORES:
        vals = [r[key] for r in rows if isinstance(r.get(key), (int, float)) and math.isfinite(r[key])]
        if vals:
            out[key] = float(vals[-1])
    return out


def _experiment_of(run: Path, root: Path, meta: dict) -> str:
    return meta.get("experiment") or (run.parent.name if run != root else run.name)


def _algo_task(store) -> tuple[str, str]:
    """(algo, terrain) from config.yaml; a gym run's task is its env id."""
    try:
        cfg = store.config()
        algo = str(cfg.algo.name)
        task = str(cfg.terrain.name) if cfg.env.name == "go2" else str(cfg.env.id)
    except Exception:  # an old or partial config.yaml: the table still lists the run
        return "-", "-"
    return algo, task


def _experiment_table(per_experiment: dict[str, list[dict]]):
    """Per experiment: mean ± std (over its seeds) of the last tracking ratio and style score."""
    import numpy as np
    from rich.table import Table

    table = Table(title="experiments: last value, mean ± std over runs")
    for col in ("experiment", "runs", *_SCORES):
        table.add_column(col, justify="left" if col == "experiment" else "right")
    for name, scores in sorted(per_experiment.items()):
        cells = []
        for key in _SCORES:
            vals = np.array([s[key] for s in scores if key in s])
            # std over runs (ddof=1); one run has no spread to show
            cells.append(
                "-"
                if not len(vals)
                else f"{vals.mean():.3g}"
                if len(vals) == 1
                else f"{vals.mean():.3g} ± {vals.std(ddof=1):.2g} (n={len(vals)})"
            )
        table.add_row(name, str(len(scores)), *cells)
    return table


def _status(run: Path, meta: dict) -> str:
    """The recorded status; a `running` run whose writer's lock is gone or stale says so."""
    from ampbench.core.runlock import DEFAULT_STALE_S, owner

    status = meta.get("status", "?")
    if status != "running":
        return status
    lock = owner(run)
    if lock is None or lock.stale_reason(DEFAULT_STALE_S):
        return "running? (no live writer: killed; resume it)"
    return status


def _fmt(v) -> str:
    if v is None:
        return "-"
    return f"{v:.0f}" if float(v).is_integer() else f"{v:.4g}"

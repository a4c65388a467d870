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
    p.add_argument("experiment", nargs="?", default=None,
                   help="experiment name or folder (default: every experiment under --runs-dir)")
    p.add_argument("--runs-dir", type=Path, default=Path("runs"))


def find_runs(root: Path) -> list[Path]:
    """Run folders (holding meta.json) at or below ``root``."""
    if (root / "meta.json").exists():
        return [root]
    return sorted(p.parent for p in root.rglob("meta.json"))


def main(args: argparse.Namespace) -> int:
    from rich.console import Console
    from rich.table import Table

    from ampbench.errors import UserError
    from ampbench.runstore import RunStore

    root = args.runs_dir
    if args.experiment:
        root = Path(args.experiment) if Path(args.experiment).is_dir() else args.runs_dir / args.experiment
    if not root.is_dir():
        raise UserError(f"no experiment folder {root}")
    runs = find_runs(root)
    table = Table(title=f"runs under {root}")
    for col in ("run", "status", "step", "env steps", *_METRICS, "updated"):
        table.add_column(col, justify="left" if col in ("run", "status") else "right")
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
        updated = (run / "metrics.csv").stat().st_mtime if (run / "metrics.csv").exists() else meta.get("start_time", 0)
        table.add_row(str(run.relative_to(root)) if run != root else run.name, _status(run, meta),
                      _fmt(last.get("step")), _fmt(last.get("env_steps")), *(_fmt(last.get(m)) for m in _METRICS),
                      time.strftime("%Y-%m-%d %H:%M", time.localtime(updated)))
    # piped output (scripts, tests) gets a wide table rather than rich's 80-column default
    Console(width=None if sys.stdout.isatty() else 200).print(table)
    if not runs:
        print(f"no runs under {root}")
    return 0


def _status(run: Path, meta: dict) -> str:
    """The recorded status; a `running` run whose writer's lock is gone or stale says so."""
    from ampbench.runlock import DEFAULT_STALE_S, owner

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

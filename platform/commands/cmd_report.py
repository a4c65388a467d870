"""`ampbench report <folders...>`: one HTML page + report.md comparing the runs' groups."""

from __future__ import annotations

import argparse
from pathlib import Path

NAME = "report"
HELP = "HTML + Markdown report: curves over seeds, IQM/CIs, gait analysis, sweep sensitivity"
DESCRIPTION = """Compare every run under the given experiment (or sweep) folders.

Runs are grouped by the config values that differ between them (e.g. algo x terrain);
seeds are replicates. Writes report.html (self-contained), report.md, curves.csv and
figures/ into --out. Examples:
  ampbench report runs/flat_sac runs/flat_ppo --out reports/flat
  ampbench report runs/wave --metric task_reward --metric disc_reward --x env_steps
  ampbench report runs/sweeps/sac_sensitivity
"""


def _threshold(text: str) -> tuple[str, float]:
    """Parse METRIC=VALUE for --threshold."""
    name, sep, value = text.partition("=")
    try:
        if not sep or not name:
            raise ValueError
        return name, float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected METRIC=VALUE, got {text!r}") from None


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "folders",
        nargs="+",
        type=Path,
        help="experiment, run or sweep folders (or names as `ampbench ls` shows them)",
    )
    p.add_argument("--runs-dir", type=Path, default=Path("runs"), help="where experiment names are looked up")
    p.add_argument("--out", type=Path, default=None, help="output folder (default: <first folder>/report)")
    p.add_argument(
        "--metric",
        action="append",
        default=None,
        help="metric to plot (repeatable; default task_reward and disc_reward)",
    )
    p.add_argument(
        "--x",
        default="step",
        choices=("step", "env_steps", "wall_time", "episodes"),
        help="curve axis (default step = vectorised env steps)",
    )
    p.add_argument(
        "--grid-step",
        type=float,
        default=None,
        help="interpolation grid spacing in x units (default 100 steps)",
    )
    p.add_argument("--raw", action="store_true", help="plot raw values instead of globally normalised ones")
    p.add_argument(
        "--threshold",
        action="append",
        type=_threshold,
        default=[],
        help="METRIC=VALUE for steps/time to threshold (default 80%% of the metric's range)",
    )
    p.add_argument("--last-n", type=int, default=5, help="final score = mean of the last N logged values")
    p.add_argument("--contact-force", type=float, default=1.0, help="rollout stance threshold (N)")
    p.add_argument(
        "--ref-height", type=float, default=0.02, help="reference stance threshold, foot height (m)"
    )
    p.add_argument("--no-snapshots", action="store_true", help="skip MuJoCo offscreen snapshots")


def main(args: argparse.Namespace) -> int:
    from ampbench.analysis.config import AnalysisConfig
    from ampbench.analysis.report import build_report
    from ampbench.core.errors import UserError

    if args.last_n < 1:
        raise UserError(f"--last-n must be at least 1, got {args.last_n}")
    cfg = AnalysisConfig(
        x=args.x,
        grid_step=args.grid_step,
        normalise=not args.raw,
        thresholds=dict(args.threshold),
        final_last_n=args.last_n,
        contact_force_threshold=args.contact_force,
        ref_height_threshold=args.ref_height,
    )
    from ampbench.core.runstore import resolve_folder

    args.folders = [resolve_folder(f, args.runs_dir) for f in args.folders]
    out = args.out or (args.folders[0] / "report")
    html = build_report(args.folders, out, args.metric, cfg, progress=True, snapshots=not args.no_snapshots)
    print(f"ampbench: wrote {html} and {html.parent / 'report.md'}")
    return 0

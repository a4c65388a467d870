"""`ampbench view <run>`: a rerun recording of the run's evaluation rollout."""

from __future__ import annotations

import argparse
from pathlib import Path

NAME = "view"
HELP = "rerun recording (.rrd) of a run's evaluation rollout: bodies, reference ghost, contacts, rewards"
DESCRIPTION = """Write <run>/view.rrd from the run's eval.npz (recorded from its checkpoint first
when there is none, as `ampbench eval` does). The recording holds the Go2's bodies in 3-D,
the reference clip as a translucent ghost beside it, foot contacts, joint angles, rewards,
the discriminator output, the command and the base velocity over time. Examples:
  ampbench view runs/flat_sac/seed=0
  ampbench view runs/flat_sac/seed=0 --spawn          # open the rerun viewer too
  rerun runs/flat_sac/seed=0/view.rrd                 # open a written recording later
"""


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "run", type=Path, help="run folder runs/<experiment>/<run>, or its name as `ampbench ls` shows it"
    )
    p.add_argument("--out", type=Path, default=None, help="output .rrd (default <run>/view.rrd)")
    p.add_argument("--runs-dir", type=Path, default=Path("runs"), help="where run names are looked up")
    p.add_argument("--spawn", action="store_true", help="open the rerun viewer on the recording")
    p.add_argument("--contact-force", type=float, default=1.0, help="stance threshold (N) for contacts")


def _spawn(path: Path) -> None:
    """Open the viewer shipped with rerun-sdk when there is a display to show it on."""
    import os
    import subprocess
    import sys

    if not (
        os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY") or sys.platform in ("darwin", "win32")
    ):
        print(f"ampbench: no display for the viewer; open the recording elsewhere with `rerun {path}`")
        return
    subprocess.Popen([sys.executable, "-m", "rerun", str(path)], start_new_session=True)
    print(f"ampbench: opened the rerun viewer on {path}")


def main(args: argparse.Namespace) -> int:
    from ampbench.analysis.config import AnalysisConfig
    from ampbench.analysis.view import record_view
    from ampbench.core.runstore import resolve_folder

    def record_rollout(run_dir: Path) -> Path:
        # no eval.npz yet: recorded from the checkpoint first, as `ampbench eval` does (torch and
        # the builders are imported only then)
        from ampbench.composition.evaluate import evaluate_run

        return evaluate_run(run_dir)

    cfg = AnalysisConfig(contact_force_threshold=args.contact_force)
    path = record_view(resolve_folder(args.run, args.runs_dir), args.out, cfg, record_rollout=record_rollout)
    print(f"ampbench: wrote {path}")
    if args.spawn:
        _spawn(path)
    return 0

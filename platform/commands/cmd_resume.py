"""`ampbench resume <run>`: continue a run from its last checkpoint."""

from __future__ import annotations

import argparse
from pathlib import Path

NAME = "resume"
HELP = "continue a run from its last checkpoint (no metric row lost or duplicated)"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("run", type=Path, help="run folder runs/<experiment>/<run>")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def main(args: argparse.Namespace) -> int:
    from ampbench.composition.launchers import resume_job

    # the one launch path (launchers): meta.json's overrides, resume=true. No checkpoint (killed
    # before its first one): train_run starts the run over and says so; a corrupt one fails in
    # train_run's (single) load, recorded in meta.json
    status = resume_job(args.run, quiet=args.quiet)
    print(f"ampbench: {args.run}: {status}")
    return 0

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
    from ampbench.compose import compose_run
    from ampbench.errors import UserError
    from ampbench.runstore import RunStore
    from ampbench.train import train_run

    store = RunStore(args.run)
    meta = store.meta()
    if not meta:
        raise UserError(f"cannot resume {args.run}: no run there (meta.json missing)")
    # no checkpoint (killed before its first one): train_run starts the run over and says so;
    # a corrupt one fails in train_run's (single) load, recorded in meta.json
    overrides = [o for o in meta.get("overrides", []) if not o.startswith("resume=")]
    cfg = compose_run(overrides + ["resume=true"] + (["log.progress=false"] if args.quiet else []))
    train_run(cfg, args.run, overrides=overrides)
    print(f"ampbench: {args.run}: {store.meta().get('status')}")
    return 0

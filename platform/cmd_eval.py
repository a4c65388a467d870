"""`ampbench eval <run>`: deterministic rollout of a checkpoint under a command schedule."""

from __future__ import annotations

import argparse
from pathlib import Path

NAME = "eval"
HELP = "record a deterministic rollout of a run's checkpoint (walk speed, then trot) into eval.npz"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("run", type=Path, help="run folder runs/<experiment>/<run>")
    p.add_argument("overrides", nargs="*", help="eval.* settings, e.g. eval.terrain_level=0 eval.terrain_column=2")
    p.add_argument("--out", type=Path, default=None, help="output file (default <run>/eval.npz)")


def main(args: argparse.Namespace) -> int:
    from ampbench.evaluate import evaluate_run

    path = evaluate_run(args.run, args.out, args.overrides)
    print(f"ampbench: wrote {path}")
    return 0

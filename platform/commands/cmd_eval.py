"""`ampbench eval <run>`: deterministic rollout of a checkpoint under a command schedule."""

from __future__ import annotations

import argparse
from pathlib import Path

NAME = "eval"
HELP = "record a deterministic rollout of a run's checkpoint (walk speed, then trot) into eval.npz"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "run", type=Path, help="run or experiment folder (every seed), or its name as `ampbench ls` shows it"
    )
    p.add_argument(
        "overrides", nargs="*", help="eval.* settings, e.g. eval.terrain_level=0 eval.terrain_column=2"
    )
    p.add_argument(
        "--out", type=Path, default=None, help="output file (default <run>/eval.npz; one run only)"
    )
    p.add_argument("--runs-dir", type=Path, default=Path("runs"), help="where experiment names are looked up")


def main(args: argparse.Namespace) -> int:
    from ampbench.commands.cmd_ls import find_runs
    from ampbench.core.errors import UserError
    from ampbench.composition.evaluate import evaluate_run
    from ampbench.core.runstore import resolve_folder

    folder = resolve_folder(args.run, args.runs_dir)
    # an experiment folder: every run in it (each seed), each into its own eval.npz
    runs = find_runs(folder) if folder.is_dir() else [folder]
    if not runs:
        raise UserError(f"no run under {folder}: no meta.json there")
    if args.out and len(runs) > 1:
        raise UserError(f"--out names one file but {folder} holds {len(runs)} runs: leave --out out")
    for run in runs:
        path = evaluate_run(run, args.out, args.overrides)
        print(f"ampbench: wrote {path}")
    return 0

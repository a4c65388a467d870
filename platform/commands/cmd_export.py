"""`ampbench export <run or study> --slim OUT`: the parts of runs worth moving, a few MB each.

Each run folder is copied as config.yaml, meta.json, metrics.csv, eval.npz and a slim
checkpoints/last.pt: the actor with its observation normaliser and the discriminator with its
normaliser (no critic, optimiser or replay). `ampbench report`, `ampbench eval` and
`init_from=` (init_parts=actor) read such a folder like the run itself; it cannot be resumed
(no critic, optimiser or replay to continue from).
"""

from __future__ import annotations

import argparse
import shutil
from pathlib import Path

from ampbench.core.errors import UserError

NAME = "export"
HELP = "copy runs (or a whole study) with slim checkpoints: `ampbench export runs/studies/x --slim OUT`"
FILES = ("config.yaml", "meta.json", "metrics.csv", "eval.npz")
# learner state entries kept: the policy and what it needs to act, the discriminator to score
SLIM_PARTS = ("actor", "norm", "amp", "step")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("source", type=Path, help="a run folder, an experiment folder or a study folder")
    p.add_argument(
        "--slim",
        type=Path,
        required=True,
        metavar="OUT",
        help="output folder (the same layout as the source; must not exist)",
    )


def run_folders(source: Path) -> list[Path]:
    """Run folders (holding meta.json) at or under ``source``, failed ones moved aside excluded."""
    from ampbench.commands.cmd_ls import find_runs

    return [p for p in find_runs(source) if ".failed" not in p.relative_to(source).parts]


def slim_state(state: dict) -> dict:
    """A checkpoint with only the policy's and the discriminator's parts of the learner."""
    learner = {k: v for k, v in state["learner"].items() if k in SLIM_PARTS}
    trainer = {k: v for k, v in state.get("trainer", {}).items() if k != "torch_rng"}
    return {"learner": learner, "trainer": trainer, "slim": True}


def export_run(src: Path, dst: Path) -> int:
    """Copy one run slim into ``dst``; returns the bytes written."""
    import io

    import torch

    from ampbench.core.runstore import RunStore, atomic_write_bytes

    dst.mkdir(parents=True, exist_ok=False)
    for name in FILES:
        if (src / name).is_file():
            shutil.copy2(src / name, dst / name)
    store = RunStore(src)
    if store.checkpoint_path.exists():
        buf = io.BytesIO()
        torch.save(slim_state(store.load_checkpoint()), buf)
        atomic_write_bytes(dst / "checkpoints" / "last.pt", buf.getvalue())
    RunStore(dst).update_meta(slim_export_of=str(src))
    return sum(f.stat().st_size for f in dst.rglob("*") if f.is_file())


def main(args: argparse.Namespace) -> int:
    src, out = Path(args.source), Path(args.slim)
    if not src.is_dir():
        raise UserError(f"{src}: no such run, experiment or study folder")
    if out.exists():
        raise UserError(f"--slim {out} exists: choose a new folder")
    runs = run_folders(src)
    if not runs:
        raise UserError(f"{src}: no runs (no run folder with a meta.json under it)")
    total = 0
    for run in runs:
        total += export_run(run, out / run.relative_to(src) if run != src else out)
    out.mkdir(parents=True, exist_ok=True)
    for extra in ("study.yaml",):  # a study's plan travels with its runs
        if (src / extra).is_file():
            shutil.copy2(src / extra, out / extra)
    print(f"ampbench: exported {len(runs)} run(s) to {out} ({total / 1e6:.1f} MB)")
    return 0

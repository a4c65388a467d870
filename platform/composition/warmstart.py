"""Warm start: initialise a learner from another run's checkpoint (actor only, or all)."""

from __future__ import annotations

from pathlib import Path

from ampbench.core.errors import UserError
from ampbench.core.runstore import RunStore, load_learner_state


def resolve_init_from(init_from: str | Path, seed: int, runs_dir: str | Path = "runs") -> Path:
    """A run folder as given, or in an experiment folder the run of the same seed (names as `ls` shows)."""
    from ampbench.core.runstore import resolve_folder

    src = resolve_folder(init_from, runs_dir)
    if (src / "meta.json").exists():
        return src
    if not src.is_dir():
        raise UserError(f"init_from={src}: no such run or experiment folder")
    runs = sorted(p for p in src.iterdir() if (p / "meta.json").exists())
    for run in runs:
        if RunStore(run).meta().get("seed") == seed:
            return run
    raise UserError(f"init_from={src}: no run with seed {seed} among its {len(runs)} runs")


def warm_start(learner, init_from: str | Path, seed: int, parts: str, runs_dir: str | Path = "runs") -> Path:
    """Load ``parts`` (actor | all) of the matching run's last checkpoint into ``learner``."""
    if parts not in ("actor", "all"):
        raise UserError(f"init_parts={parts!r}: choose actor or all")
    src = resolve_init_from(init_from, seed, runs_dir)
    store = RunStore(src)
    load_learner_state(learner, store.load_checkpoint(), store.checkpoint_path, parts)
    return src

"""One run of a study, in its own process: train (or resume) it, then record its rollout.

Started by the study's scheduler as ``python -m ampbench.commands.study_job <study folder> <run id>``;
exit status 0 when the run completed (and, if the stage asks for it, eval.npz was written).
"""

from __future__ import annotations

import sys
from pathlib import Path


def release_gpu_memory() -> None:
    """Give the finished training's cached blocks back to the card before the evaluation starts.

    Without it the evaluation allocated on top of the training's 15 GiB cache: with four AMP+SAC
    runs of a study packed on an H100 ending together, three evaluations ran out of memory.
    """
    import gc

    import torch

    gc.collect()  # the learner, replay and graphs of the training, no longer referenced
    if torch.cuda.is_initialized():
        torch.cuda.empty_cache()


def run_one(folder: Path, run_id: str) -> int:
    from ampbench.core.errors import UserError
    from ampbench.composition.launchers import train_job
    from ampbench.core.runstore import RunStore
    from ampbench.commands.study import read_plan_file, runs_of

    runs = {r.id: r for r in runs_of(read_plan_file(folder))}
    if run_id not in runs:
        raise UserError(f"study {folder}: no run {run_id!r} in its plan")
    run = runs[run_id]
    run_dir = Path(folder) / run.id
    store = RunStore(run_dir)
    if store.meta().get("status") != "completed":
        status = train_job(run.overrides, resume=store.exists(), run_dir=run_dir, quiet=True)
        if status != "completed":
            print(f"ampbench: {run_dir}: {status}", file=sys.stderr)
            return 1
    if run.rollout and not (run_dir / "eval.npz").is_file():
        from ampbench.composition.evaluate import evaluate_run

        release_gpu_memory()
        evaluate_run(run_dir)
    return 0


def main(argv: list[str] | None = None) -> int:
    import os

    from ampbench.core.errors import UserError

    argv = sys.argv[1:] if argv is None else argv
    os.environ.setdefault("TORCHRL_CONSOLE_STREAM", "stderr")
    if len(argv) != 2:
        print("usage: python -m ampbench.commands.study_job <study folder> <run id>", file=sys.stderr)
        return 2
    try:
        return run_one(Path(argv[0]), argv[1])
    except UserError as e:
        print(f"ampbench: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("ampbench: interrupted", file=sys.stderr)
        return 130
    except Exception as e:  # the run's meta.json holds the details where the run got that far
        print(f"ampbench: {argv[1]} failed: {type(e).__name__}: {e}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())

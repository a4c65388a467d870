"""`ampbench sweep`: an Optuna study over hyper-parameters, each trial a real training run.

Also the entry point of a sweep's worker processes (``python -m ampbench.commands.cmd_sweep <sweep folder>
--index i``): the sweeps package imports only ampbench's core, so this command layer hands it the
calls that compose and train a run (:func:`sweep_platform`).
"""

from __future__ import annotations

import sys

NAME = "sweep"
HELP = "Optuna study over hyper-parameters (sweep=<config> [workers=N] [storage=URL] [trial overrides])"


def add_arguments(parser) -> None:
    """Register the sweep's arguments: Hydra-style key=value tokens."""
    parser.add_argument(
        "overrides",
        nargs="*",
        metavar="key=value",
        help="sweep=<name> (platform/config/sweep), sweep.<field>=..., workers=N, storage=URL "
        "(sqlite:///..., postgresql://..., journal:<file>); any other override goes to every trial",
    )


def sweep_platform():
    """The platform's calls a sweep runs its trials with (an ``ampbench.sweeps.trial.SweepPlatform``)."""
    from ampbench.composition.compose import compose_run
    from ampbench.composition.launchers import device_for_worker, train_job, visible_gpus
    from ampbench.sweeps.trial import SweepPlatform

    def train(cfg, run_dir, callbacks=(), quiet=False, overrides=None):
        # the trial's already composed config, its overrides as given (no default scale added)
        return train_job(
            list(overrides or []),
            run_dir=run_dir,
            callbacks=callbacks,
            quiet=quiet,
            cfg=cfg,
            default_scale=False,
        )

    def worker_gpu(index: int):
        # the launcher's round robin; one GPU (or none) is left as it is
        gpus = visible_gpus()
        return int(device_for_worker(index, gpus).split(":")[1]) if len(gpus) > 1 else None

    return SweepPlatform(
        compose=compose_run,
        train=train,
        worker_gpu=worker_gpu,
        worker_command=(sys.executable, "-m", "ampbench.commands.cmd_sweep"),
    )


def main(args) -> int:
    """Run (or continue) the sweep; exit status 1 if a worker process died."""
    from ampbench.sweeps.runner import run_sweep

    return run_sweep(list(args.overrides), sweep_platform())


def worker_main(argv=None) -> int:
    """A worker process of a sweep started by `ampbench sweep workers=N`."""
    from ampbench.sweeps.worker import main as run_worker_process

    return run_worker_process(sys.argv[1:] if argv is None else argv, sweep_platform())


if __name__ == "__main__":
    sys.exit(worker_main())

"""`ampbench sweep`: an Optuna study over hyper-parameters, each trial a real training run."""

from __future__ import annotations

NAME = "sweep"
HELP = "Optuna study over hyper-parameters (sweep=<config> [workers=N] [storage=URL] [trial overrides])"


def add_arguments(parser) -> None:
    """Register the sweep's arguments: Hydra-style key=value tokens."""
    parser.add_argument(
        "overrides", nargs="*", metavar="key=value",
        help="sweep=<name> (platform/config/sweep), sweep.<field>=..., workers=N, storage=URL "
             "(sqlite:///..., postgresql://..., journal:<file>); any other override goes to every trial",
    )


def main(args) -> int:
    """Run (or continue) the sweep; exit status 1 if a worker process died."""
    from ampbench.sweeps.runner import run_sweep

    return run_sweep(list(args.overrides))

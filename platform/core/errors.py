"""User-facing errors: the CLI prints them as one line and exits with status 2 (a failed run: 1)."""


class UserError(Exception):
    """Bad input from the user (a config value, a path, a range): one line, exit status 2."""


class RunPruned(Exception):
    """Raised from a trainer callback (e.g. an Optuna pruner) to stop a run with status ``pruned``."""


class TrainingDiverged(RuntimeError):
    """A run's losses, actions or parameters became NaN or inf: the run stops as ``diverged``,
    its last (finite) checkpoint kept."""


class RunFailed(Exception):
    """A run ended ``failed``; the message is the one line recorded in its meta.json (exit status 1)."""

    def __init__(self, reason: str, run_dir=None) -> None:
        super().__init__(reason)
        self.run_dir = run_dir


class RunInterrupted(KeyboardInterrupt):
    """SIGTERM / SIGINT stopped a run between iterations: status ``interrupted``, checkpoint written
    when the training loop had started. A KeyboardInterrupt so that launchers stop the other jobs."""

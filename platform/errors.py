"""User-facing errors: the CLI prints them as one line and exits with status 2."""


class UserError(Exception):
    """Bad input from the user (a config value, a path, a range): one line, exit status 2."""


class RunPruned(Exception):
    """Raised from a trainer callback (e.g. an Optuna pruner) to stop a run with status ``pruned``."""


class TrainingDiverged(RuntimeError):
    """A run's losses or actions became NaN or inf: the run stops, marked ``failed`` with this reason."""

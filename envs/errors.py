"""Errors the environments raise that the platform treats specially."""


class NonFiniteActionError(ValueError):
    """An action with NaN or inf entries (from a diverged policy, usually): the trainer stops the run."""

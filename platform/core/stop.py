"""SIGTERM / SIGINT during a run: a flag the training loop reads, never an exception mid-step.

Python raises KeyboardInterrupt wherever the main thread happens to be; inside TorchRL or
tensordict code that surfaced as unrelated errors ("Converting a tensordict to boolean value is
not permitted") and the run was recorded `failed`. Here the first signal only sets a flag: the
loop checks it between iterations, checkpoints and ends `interrupted` (a signal during the build
ends it `interrupted` without a checkpoint: `resume` starts it over). A second signal means
"now": the status is written, the lock released, and the process exits at once.
"""

from __future__ import annotations

import os
import signal
import sys
import threading

from ampbench.core.errors import RunInterrupted

_SIGNALS = (signal.SIGTERM, signal.SIGINT)


class StopSignals:
    """Context manager installing the handlers (main thread only; elsewhere signals stay as they are)."""

    def __init__(self, lock=None) -> None:
        self.signum: int | None = None
        self.store = None  # the RunStore, once the folder exists: the second signal writes its status
        self.lock = lock
        self._previous: dict[int, object] = {}

    def __enter__(self) -> "StopSignals":
        if threading.current_thread() is threading.main_thread():
            self._previous = {s: signal.signal(s, self._handler) for s in _SIGNALS}
        return self

    def __exit__(self, *exc) -> None:
        for s, h in self._previous.items():
            signal.signal(s, h)
        self._previous = {}

    @property
    def name(self) -> str:
        return signal.Signals(self.signum).name if self.signum else ""

    def _handler(self, signum, frame) -> None:
        if self.signum is None:
            self.signum = signum
            print(
                f"ampbench: {signal.Signals(signum).name}: stopping after this iteration with a "
                "checkpoint (send it again to stop at once)",
                file=sys.stderr,
                flush=True,
            )
            return
        try:
            if self.store is not None:
                self.store.set_status(
                    "interrupted",
                    error=f"{self.name} then {signal.Signals(signum).name}: "
                    "stopped at once, without a new checkpoint",
                )
            if self.lock is not None:
                self.lock.release()
        finally:
            os._exit(128 + signum)

    def check(self, where: str) -> None:
        """Raise RunInterrupted if a signal came (``where``: what the run was doing)."""
        if self.signum is not None:
            raise RunInterrupted(f"{self.name} {where}")

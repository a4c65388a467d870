"""Live progress of a training run (rich), or one log line per metrics row with --quiet."""

from __future__ import annotations

import logging
import sys

from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)

_log = logging.getLogger("ampbench.run")
_SHOWN = ("task_reward", "disc_reward", "episode_return", "eval_return")


class TrainProgress:
    """A progress bar over vectorised env steps with steps/s and the latest rewards."""

    def __init__(self, total_steps: int, num_envs: int, enabled: bool) -> None:
        self.enabled = enabled and sys.stderr.isatty()
        # a log file or pipe gets whole lines, not rich's 80-column wrapping
        self.console = Console(stderr=True, width=None if sys.stderr.isatty() else 240)
        self.total = total_steps
        self._bar = None
        if self.enabled:
            self._bar = Progress(
                TextColumn("[bold]train"),
                BarColumn(),
                MofNCompleteColumn(),
                TextColumn("{task.fields[info]}"),
                TimeElapsedColumn(),
                TimeRemainingColumn(),
                console=self.console,
            )
            self._task = self._bar.add_task("train", total=total_steps, info="")

    def __enter__(self) -> "TrainProgress":
        if self._bar is not None:
            self._bar.__enter__()
        return self

    def __exit__(self, *exc) -> None:
        if self._bar is not None:
            self._bar.__exit__(*exc)

    def advance(self, step: int) -> None:
        if self._bar is not None:
            self._bar.update(self._task, completed=step)

    def show(self, row: dict[str, float]) -> None:
        parts = [f"{row['steps_per_s']:.0f} env steps/s"]
        parts += [f"{k} {row[k]:.3g}" for k in _SHOWN if k in row]
        info = "  ".join(parts)
        line = f"step {int(row['step'])}/{self.total}  {info}"
        _log.info(line)  # run.log keeps every line, bar or not
        if self._bar is not None:
            self._bar.update(self._task, info=info)
        else:
            self.console.print(line, highlight=False)

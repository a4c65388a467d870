"""A run's own log file (``<run>/run.log``): console lines, warnings and library log records.

Library loggers (TorchRL's ``[torchrl][INFO]`` lines) write to the console by default, which
breaks a live progress bar; during a run their records go to run.log instead, together with
Python warnings and each metrics line the console shows, so a run folder says what happened
to it even when the console output is gone (a SLURM job, a closed terminal).
"""

from __future__ import annotations

import contextlib
import logging
from pathlib import Path

LOG_FILE = "run.log"
_LIBRARIES = ("torchrl", "tensordict", "hydra", "optuna", "py.warnings", "ampbench")
log = logging.getLogger("ampbench.run")


@contextlib.contextmanager
def run_log(run_dir: Path):
    """Route library and warning records to ``run_dir/run.log`` while the block runs."""
    handler = logging.FileHandler(Path(run_dir) / LOG_FILE, encoding="utf-8")
    handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)s [%(name)s] %(message)s"))
    saved = []
    for name in _LIBRARIES:
        lg = logging.getLogger(name)
        console = [h for h in lg.handlers if type(h) is logging.StreamHandler]
        saved.append((lg, console, lg.level, lg.propagate))
        for h in console:
            lg.removeHandler(h)
        lg.addHandler(handler)
        lg.propagate = False
        if lg.level == logging.NOTSET or lg.level > logging.INFO:
            lg.setLevel(logging.INFO)
    logging.captureWarnings(True)
    try:
        yield log
    finally:
        logging.captureWarnings(False)
        for lg, console, level, propagate in saved:
            lg.removeHandler(handler)
            for h in console:
                lg.addHandler(h)
            lg.setLevel(level)
            lg.propagate = propagate
        handler.close()

"""Provenance of a run: git commit and dirty flag, package versions, device, command line."""

from __future__ import annotations

import importlib.metadata
import platform as _stdlib_platform  # the standard-library module, not this package
import socket
import os
import re
import subprocess
import sys
from pathlib import Path

_PACKAGES = (
    "ampbench",
    "torch",
    "torchrl",
    "tensordict",
    "mujoco",
    "mujoco-warp",
    "warp-lang",
    "hydra-core",
    "optuna",
    "numpy",
)


def git_state(where: Path | None = None) -> dict[str, object]:
    """Commit and dirty flag of the source tree the package runs from (None outside git)."""
    where = where or Path(__file__).resolve().parent

    def git(*args: str) -> str | None:
        try:
            out = subprocess.run(["git", *args], cwd=where, capture_output=True, text=True, timeout=10)
        except (OSError, subprocess.TimeoutExpired):
            return None
        return out.stdout.strip() if out.returncode == 0 else None

    commit = git("rev-parse", "HEAD")
    dirty = git("status", "--porcelain", "--untracked-files=no")
    return {"git_commit": commit, "git_dirty": bool(dirty) if dirty is not None else None}


def versions() -> dict[str, str]:
    out = {"python": sys.version.split()[0]}
    for name in _PACKAGES:
        try:
            out[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            pass
    return out


def device_name(device: str) -> str:
    import torch

    if str(device).startswith("cuda") and torch.cuda.is_available():
        return torch.cuda.get_device_name(torch.device(device))
    return (
        f"cpu ({_stdlib_platform.processor() or _stdlib_platform.machine()}, "
        f"{torch.get_num_threads()} threads)"
    )


# ``scheme://user:password@host``: the password of a storage URL (a sweep's PostgreSQL)
_URL_PASSWORD = re.compile(r"(\b[a-zA-Z][\w+.-]*://[^/\s:@]*:)[^@\s/]+@")
REDACTED = "***"


def redact(text: str) -> str:
    """``text`` with every URL password replaced by ***: what meta.json, sweep.yaml, logs and
    error messages may hold."""
    return _URL_PASSWORD.sub(lambda m: f"{m.group(1)}{REDACTED}@", str(text))


def command() -> str:
    """The user's command line (Hydra's launchers rewrite sys.argv; the CLI keeps the original)."""
    return redact(os.environ.get("AMPBENCH_COMMAND") or " ".join(sys.argv))


def collect(device: str) -> dict[str, object]:
    return {
        **git_state(),
        "versions": versions(),
        "device": str(device),
        "device_name": device_name(device),
        "host": socket.gethostname(),
        "command": command(),
        "pid": os.getpid(),
    }

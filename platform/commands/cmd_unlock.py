"""`ampbench unlock <run>`: remove a run folder's writer lock (its owner is dead or unreachable)."""

from __future__ import annotations

import argparse
from pathlib import Path

NAME = "unlock"
HELP = "remove a run folder's lock (run.lock) left by a process that died or runs on an unreachable host"
DESCRIPTION = """A run folder is locked by the process training into it (run.lock: host, pid,
heartbeat). A lock whose process is gone (same host) or whose heartbeat is older than
run.lock_stale_s is taken over automatically; this command removes one at once, e.g. after a
node of a cluster went down. It refuses a lock whose process is alive on this host unless
--force is given (two writers in one folder would duplicate metric rows).
  ampbench unlock runs/<experiment>/seed=0"""


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("run", type=Path, help="run folder runs/<experiment>/<run>")
    p.add_argument("--force", action="store_true", help="remove it even if its process is alive on this host")


def main(args: argparse.Namespace) -> int:
    import socket

    from ampbench.core.errors import UserError
    from ampbench.core.runlock import pid_alive, force_unlock, owner

    if not args.run.is_dir():
        raise UserError(f"no run folder {args.run}")
    current = owner(args.run)
    if current is None:
        print(f"ampbench: {args.run} is not locked")
        return 0
    if current.host == socket.gethostname() and current.pid and pid_alive(current.pid) and not args.force:
        raise UserError(
            f"{args.run} is locked by live process {current.pid} on this host: stop it first "
            "(SIGTERM checkpoints it), or pass --force"
        )
    force_unlock(args.run)
    print(f"ampbench: removed the lock of {args.run} held by {current.describe()}")
    return 0

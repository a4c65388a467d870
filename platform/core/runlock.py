"""The writer's lock of a run folder: one process at a time trains into a folder.

``<run>/run.lock`` is created with ``O_CREAT | O_EXCL`` (atomic on local file systems and on
NFSv3+, unlike ``flock``, which NFS may emulate or ignore). It holds the owner's host, pid,
process start time and a heartbeat time that the training loop refreshes. A lock is stale, and
may be taken over, when

- its owner ran on this host and that process is gone (pid dead, or reused by another process:
  the start time differs), or
- its heartbeat is older than ``stale_s`` seconds: the only signal that crosses hosts (runs of
  a study may be on other SLURM nodes sharing the folder over NFS), so ``stale_s`` must exceed
  the longest pause between heartbeats (the build, an evaluation) plus the hosts' clock skew.

Taking a stale lock over goes through a second O_EXCL file (``run.lock.takeover``) so that two
processes that both saw the same stale lock cannot both take it. Use::

    lock = RunLock(run_dir, stale_s=600).acquire()   # RunLocked (a UserError) names a live owner
    lock.refresh()                                   # in the loop; cheap, rate-limited
    lock.release()
    owner(run_dir)                                   # LockOwner | None, for `ls`, `study`, `unlock`
"""

from __future__ import annotations

import json
import os
import socket
import sys
import time
import uuid
from dataclasses import asdict, dataclass
from pathlib import Path

from ampbench.core.errors import UserError

LOCK_FILE = "run.lock"
DEFAULT_STALE_S = 600.0
_TAKEOVER_STALE_S = 60.0  # a takeover file left by a process killed mid-takeover


class RunLocked(UserError):
    """Another live process writes this run folder."""


class LockLost(RuntimeError):
    """Our lock was taken over (our heartbeat went stale): this process must stop writing."""


def proc_start(pid: int) -> str:
    """The process's start time in clock ticks since boot (Linux), '' elsewhere: tells pid reuse apart."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
        return stat.rsplit(")", 1)[1].split()[19]
    except (OSError, IndexError):
        return ""


def pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, owned by someone else
        return True
    return True


@dataclass
class LockOwner:
    host: str
    pid: int
    started: float  # when the lock was taken (time.time())
    heartbeat: float  # last refresh (time.time() of the owner's host)
    proc_start: str = ""
    command: str = ""
    token: str = ""

    def describe(self) -> str:
        age = max(0.0, time.time() - self.heartbeat)
        return f"{self.host} pid {self.pid} (heartbeat {age:.0f} s ago)"

    def stale_reason(self, stale_s: float) -> str | None:
        """Why this lock may be taken over, or None while its owner looks alive."""
        if self.host == socket.gethostname():
            if not pid_alive(self.pid):
                return f"process {self.pid} is gone"
            start = proc_start(self.pid)
            if self.proc_start and start and start != self.proc_start:
                return f"pid {self.pid} now belongs to another process"
        age = time.time() - self.heartbeat
        if age > stale_s:
            return f"heartbeat {age:.0f} s old (limit run.lock_stale_s={stale_s:g})"
        return None


def owner(run_dir: str | Path) -> LockOwner | None:
    """The lock's owner as written in ``run.lock``; None when the folder is not locked.

    An unreadable lock file (a writer killed between create and write) reads as an owner with
    pid 0 and the file's modification time as heartbeat: stale after ``stale_s``.
    """
    path = Path(run_dir) / LOCK_FILE
    try:
        text = path.read_text()
        mtime = path.stat().st_mtime
    except FileNotFoundError:
        return None
    try:
        data = json.loads(text)
        return LockOwner(**{k: data[k] for k in LockOwner.__dataclass_fields__ if k in data})
    except (ValueError, TypeError, KeyError):
        return LockOwner(host="?", pid=0, started=mtime, heartbeat=mtime)


def _command() -> str:
    """The user's command line with URL passwords redacted (a sweep's storage URL holds one)."""
    from ampbench.core.provenance import command

    return command()


class RunLock:
    """The exclusive writer's lock of one run folder (see the module docstring)."""

    def __init__(
        self, run_dir: str | Path, stale_s: float = DEFAULT_STALE_S, refresh_s: float | None = None
    ) -> None:
        self.path = Path(run_dir) / LOCK_FILE
        self.stale_s = float(stale_s)
        # refresh often enough that a live owner never looks stale, rarely enough to cost nothing
        self.refresh_s = refresh_s if refresh_s is not None else max(0.5, min(30.0, self.stale_s / 10))
        self.me = LockOwner(
            host=socket.gethostname(),
            pid=os.getpid(),
            started=0.0,
            heartbeat=0.0,
            proc_start=proc_start(os.getpid()),
            command=_command()[:300],  # redacted first: no storage password in the lock
            token=uuid.uuid4().hex,
        )
        self.held = False
        self._last = 0.0

    def acquire(self, note=None) -> "RunLock":
        """Take the lock, taking over a stale one (``note(text)`` is told); RunLocked otherwise."""
        note = note or (lambda text: print(f"ampbench: {text}", file=sys.stderr))
        self.path.parent.mkdir(parents=True, exist_ok=True)
        for _ in range(5):
            if self._create():
                return self
            current = owner(self.path.parent)
            if current is None:
                continue  # released between our create and our read: try again
            reason = current.stale_reason(self.stale_s)
            if reason is None:
                raise RunLocked(
                    f"run {self.path.parent} is being written by {current.describe()}; "
                    f"wait for it, stop it, or `ampbench unlock {self.path.parent}` if it is dead"
                )
            if self._take_over(current, reason, note):
                return self
        raise RunLocked(f"could not lock {self.path.parent}: its lock keeps changing hands")

    def _create(self) -> bool:
        now = time.time()
        self.me.started = self.me.heartbeat = now
        try:
            fd = os.open(self.path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError:
            return False
        with os.fdopen(fd, "w") as f:
            f.write(json.dumps(asdict(self.me)))
            f.flush()
            os.fsync(f.fileno())
        self.held, self._last = True, time.monotonic()
        return True

    def _take_over(self, stale: LockOwner, reason: str, note) -> bool:
        """Replace a stale lock; False when another process is taking it over at the same time."""
        guard = self.path.with_name(LOCK_FILE + ".takeover")
        try:
            fd = os.open(guard, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError:
            try:
                if time.time() - guard.stat().st_mtime > _TAKEOVER_STALE_S:
                    guard.unlink()
            except FileNotFoundError:
                pass
            time.sleep(0.2)
            return False
        os.close(fd)
        try:
            again = owner(self.path.parent)  # re-read under the guard: it may have been taken meanwhile
            if again is not None and (again.token != stale.token or again.stale_reason(self.stale_s) is None):
                return False
            self.path.unlink(missing_ok=True)
            if not self._create():
                return False
        finally:
            guard.unlink(missing_ok=True)
        note(f"took over the stale lock of {self.path.parent} from {stale.host} pid {stale.pid}: {reason}")
        return True

    def refresh(self, force: bool = False) -> None:
        """Write a new heartbeat (at most every ``refresh_s`` seconds); LockLost if no longer ours."""
        if not self.held:
            return
        now = time.monotonic()
        if not force and now - self._last < self.refresh_s:
            return
        self._last = now
        current = owner(self.path.parent)
        if current is None or current.token != self.me.token:
            self.held = False
            who = current.describe() if current else "nobody (the lock file was removed)"
            raise LockLost(
                f"the lock of {self.path.parent} was taken over by {who}: stopping without writing"
            )
        self.me.heartbeat = time.time()
        tmp = self.path.with_name(f".{LOCK_FILE}.tmp{os.getpid()}")
        tmp.write_text(json.dumps(asdict(self.me)))
        os.replace(tmp, self.path)

    def release(self) -> None:
        """Remove the lock file if it is still ours."""
        if not self.held:
            return
        self.held = False
        current = owner(self.path.parent)
        if current is not None and current.token == self.me.token:
            self.path.unlink(missing_ok=True)

    def __enter__(self) -> "RunLock":
        return self.acquire() if not self.held else self

    def __exit__(self, *exc) -> None:
        self.release()


def force_unlock(run_dir: str | Path) -> LockOwner | None:
    """Remove a run folder's lock whoever holds it; returns the owner it had."""
    current = owner(run_dir)
    (Path(run_dir) / LOCK_FILE).unlink(missing_ok=True)
    return current


def ensure_free(run_dir: str | Path, stale_s: float = DEFAULT_STALE_S) -> None:
    """RunLocked when a live process holds the folder's lock (a check before launching; the
    writer's acquire() is what excludes a second writer)."""
    current = owner(run_dir)
    if current is not None and current.stale_reason(stale_s) is None:
        raise RunLocked(
            f"run {run_dir} is being written by {current.describe()}; "
            f"wait for it, stop it, or `ampbench unlock {run_dir}` if it is dead"
        )

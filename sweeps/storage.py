"""Optuna storages of a sweep: SQLite in the sweep folder by default, any RDB URL, journal files."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Optional

import optuna

from ampbench.core.errors import UserError

JOURNAL_PREFIX = "journal:"


def default_url(folder: Path) -> str:
    """The default storage: a SQLite file next to the sweep's runs."""
    return f"sqlite:///{Path(folder).resolve() / 'study.db'}"


def resolve_url(storage: Optional[str], folder: Path) -> str:
    """The storage URL a sweep uses (None -> the default SQLite file)."""
    if storage is None or str(storage).strip() == "":
        return default_url(folder)
    return str(storage)


def is_journal(url: str) -> bool:
    """True for a journal-file storage (``journal:<file>``)."""
    return url.startswith(JOURNAL_PREFIX)


def _one_line(exc: BaseException) -> str:
    """The first line of an exception's text, for a one-line UserError (passwords redacted)."""
    from ampbench.core.provenance import redact

    text = str(exc).strip().splitlines()
    return redact(f"{type(exc).__name__}: {text[0] if text else ''}")


def engine_url(url: str) -> str:
    """The URL SQLAlchemy connects to: a bare ``postgresql://`` names the psycopg2 driver when
    only that one is installed (the ``[postgres]`` extra); SQLAlchemy 2.1 defaults to psycopg 3."""
    if not url.startswith("postgresql://"):
        return url
    import importlib.util

    if importlib.util.find_spec("psycopg") is None and importlib.util.find_spec("psycopg2") is not None:
        return "postgresql+psycopg2://" + url[len("postgresql://") :]
    return url


def open_storage(
    url: str,
    heartbeat_interval: Optional[int] = None,
    grace_period: Optional[int] = None,
    stale_callback=None,
) -> optuna.storages.BaseStorage:
    """Open (and check) a storage; an unreachable one is a UserError and nothing is written."""
    if is_journal(url):
        path = Path(url[len(JOURNAL_PREFIX) :]).expanduser()
        if not path.parent.is_dir():
            raise UserError(f"storage {url} is unreachable: folder {path.parent} does not exist")
        try:
            backend = optuna.storages.journal.JournalFileBackend(str(path))
            return optuna.storages.JournalStorage(backend)
        except Exception as exc:  # noqa: BLE001 - any failure to open is the user's storage problem
            raise UserError(f"storage {url} is unreachable: {_one_line(exc)}") from None
    if url.startswith("sqlite:///"):
        db = Path(url[len("sqlite:///") :].split("?")[0])
        if str(db) not in ("", ":memory:") and not db.parent.is_dir():
            raise UserError(f"storage {url} is unreachable: folder {db.parent} does not exist")
    kwargs = {}
    if url.startswith("sqlite"):
        # Several workers share one SQLite file: wait for its lock instead of failing at once.
        kwargs["engine_kwargs"] = {"connect_args": {"timeout": 60}}
    if heartbeat_interval:
        kwargs.update(
            heartbeat_interval=int(heartbeat_interval),
            grace_period=int(grace_period) if grace_period else None,
            heartbeat_stale_trial_callback=stale_callback,
        )
    try:
        return optuna.storages.RDBStorage(engine_url(url), **kwargs)
    except Exception as exc:  # noqa: BLE001 - driver missing, host down, bad URL: all one-line errors
        from ampbench.core.provenance import redact

        raise UserError(f"storage {redact(url)} is unreachable: {_one_line(exc)}") from None


def supports_heartbeat(storage) -> bool:
    """Whether killed workers' trials can be detected as stale on this storage."""
    return isinstance(storage, optuna.storages.RDBStorage) and bool(storage.heartbeat_interval)


class StaleTrialHandler:
    """Heartbeat-stale callback: retry the trial (Optuna) and mark its run folders interrupted."""

    def __init__(self, max_retry: int):
        self.retry = (
            optuna.storages.RetryHeartbeatStaleTrialCallback(max_retry=max_retry) if max_retry > 0 else None
        )

    def __call__(self, study, trial) -> None:
        """Called by Optuna for each trial it failed because its heartbeat stopped."""
        for run_dir in trial.user_attrs.get("run_dirs", []):
            update_meta(
                Path(run_dir),
                {"status": "interrupted", "error": "worker stopped (Optuna heartbeat went stale)"},
                only_if_status="running",
            )
        if self.retry is not None:
            self.retry(study, trial)


def update_meta(run_dir: Path, updates: dict, only_if_status: Optional[str] = None) -> bool:
    """Merge keys into a run's meta.json (temporary file + rename); False when there is none."""
    path = Path(run_dir) / "meta.json"
    if not path.is_file():
        return False
    meta = json.loads(path.read_text())
    if only_if_status is not None and meta.get("status") != only_if_status:
        return False
    meta.update(updates)
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(meta, indent=2, default=str))
    os.replace(tmp, path)
    return True

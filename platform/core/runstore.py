"""One folder per run: resolved config, metrics rows, checkpoints, status and provenance.

Everything is written so that a crash loses nothing already reported: metric rows are appended
and flushed one at a time, checkpoints and JSON files are written to a temporary file and
renamed over the old one (atomic on POSIX), and a resumed run drops the rows logged after its
last checkpoint before it logs them again, so no row is lost or duplicated.
"""

from __future__ import annotations

import csv
import io
import json
import os
import time
from pathlib import Path
from typing import Any

import torch
from omegaconf import DictConfig, OmegaConf

from ampbench.core.errors import UserError

STATUSES = ("running", "completed", "failed", "interrupted", "pruned", "diverged")
CHECKPOINT = "checkpoints/last.pt"
_TMP = ".tmp"  # temporary files are ``.<name>.tmp<pid>`` beside their target


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file and a rename.

    On any failure (a full disk: ENOSPC) the temporary file is removed and ``path`` keeps its
    old content. The folder is fsynced after the rename so that the new name survives a crash.
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}{_TMP}{os.getpid()}")
    try:
        with open(tmp, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    fsync_dir(path.parent)


def fsync_dir(folder: Path) -> None:
    """Make a rename in ``folder`` durable (POSIX); a no-op where folders cannot be opened."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def remove_temp_files(folder: Path) -> list[Path]:
    """Remove the temporary files an interrupted write left in a run folder (and checkpoints/)."""
    removed = []
    for sub in (folder, folder / "checkpoints"):
        if sub.is_dir():
            for f in sub.iterdir():
                if f.name.startswith(".") and _TMP in f.name and f.is_file():
                    f.unlink(missing_ok=True)
                    removed.append(f)
    return removed


def read_json_or_empty(path: Path) -> dict:
    """A small JSON bookkeeping file (a study job's or submission's record), {} when absent or
    unreadable (a write cut short by a kill is rewritten by the next invocation)."""
    try:
        return json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return {}


def atomic_write_text(path: Path, text: str) -> None:
    atomic_write_bytes(path, text.encode())


class MetricsWriter:
    """Appends rows to ``metrics.csv``; a row with new columns rewrites the file with a wider header."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.columns: list[str] = []
        self.rows: list[dict[str, Any]] = read_metrics(path) if path.exists() else []
        for row in self.rows:
            self.columns += [k for k in row if k not in self.columns]

    def append(self, row: dict[str, Any]) -> None:
        new = [k for k in row if k not in self.columns]
        self.rows.append(row)
        if new or not self.path.exists():
            self.columns += new
            self._rewrite()
            return
        with open(self.path, "a", newline="") as f:
            csv.DictWriter(f, self.columns).writerow(row)
            f.flush()
            os.fsync(f.fileno())

    def truncate_after(self, step: int) -> None:
        """Drop rows with ``step`` beyond a checkpoint's step (they will be logged again)."""
        self.rows = [r for r in self.rows if float(r["step"]) <= step]
        self._rewrite()

    def _rewrite(self) -> None:
        buf = io.StringIO()
        w = csv.DictWriter(buf, self.columns)
        w.writeheader()
        w.writerows(self.rows)
        atomic_write_text(self.path, buf.getvalue())


def read_metrics(path: Path) -> list[dict[str, Any]]:
    """Rows of a metrics.csv as dicts of floats (empty cells omitted)."""
    try:
        with open(path, newline="") as f:
            reader = csv.DictReader(f)
            if not reader.fieldnames or "step" not in reader.fieldnames:
                raise UserError(f"corrupt metrics file {path}: no 'step' column")
            return [
                {k: float(v) for k, v in row.items() if k is not None and v not in ("", None)}
                for row in reader
            ]
    except (ValueError, csv.Error) as e:
        raise UserError(f"corrupt metrics file {path}: {e}") from None


class RunStore:
    """The folder ``runs/<experiment>/<run>/`` of one run."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)

    # -- creation and status -------------------------------------------------------------
    @classmethod
    def create(cls, path: Path, cfg: DictConfig, provenance: dict[str, Any]) -> "RunStore":
        store = cls(path)
        if store.exists():
            raise UserError(
                f"run folder {path} exists: pass resume=true to continue it, or choose another experiment="
            )
        store.path.mkdir(parents=True, exist_ok=True)
        # backend=auto says what was asked; the header says what ran (also meta.json's "backend")
        used = f"# backend used: {provenance['backend']}\n" if provenance.get("backend") else ""
        atomic_write_text(store.path / "config.yaml", used + OmegaConf.to_yaml(cfg, resolve=True))
        now = time.time()
        store.write_meta(
            {"status": "running", "start_time": now, "start_time_iso": iso_time(now), **provenance}
        )
        return store

    def exists(self) -> bool:
        return (self.path / "meta.json").exists() or (self.path / "config.yaml").exists()

    def config(self) -> DictConfig:
        f = self.path / "config.yaml"
        if not f.exists():
            raise UserError(f"no run at {self.path}: config.yaml is missing")
        return OmegaConf.load(f)

    def meta(self) -> dict[str, Any]:
        f = self.path / "meta.json"
        try:
            return json.loads(f.read_text()) if f.exists() else {}
        except json.JSONDecodeError as e:
            raise UserError(f"corrupt meta.json in {self.path}: {e}") from None

    def write_meta(self, meta: dict[str, Any]) -> None:
        atomic_write_text(self.path / "meta.json", json.dumps(meta, indent=2, default=str))

    def update_meta(self, **fields: Any) -> None:
        self.write_meta({**self.meta(), **fields})

    def set_status(self, status: str, error: str | None = None, **extra: Any) -> None:
        """Record a status (``error``: one line saying why; ``extra``: more meta.json fields)."""
        assert status in STATUSES, status
        fields: dict[str, Any] = {"status": status, **extra}
        if status != "running":
            fields["end_time"] = time.time()
            fields["end_time_iso"] = iso_time(fields["end_time"])
        if error is not None:
            fields["error"] = error
        self.update_meta(**fields)

    # -- metrics and checkpoints ---------------------------------------------------------
    def metrics_writer(self) -> MetricsWriter:
        return MetricsWriter(self.path / "metrics.csv")

    def metrics(self) -> list[dict[str, Any]]:
        f = self.path / "metrics.csv"
        return read_metrics(f) if f.exists() else []

    @property
    def checkpoint_path(self) -> Path:
        return self.path / CHECKPOINT

    def save_checkpoint(self, state: dict[str, Any]) -> None:
        buf = io.BytesIO()
        torch.save(state, buf)
        atomic_write_bytes(self.checkpoint_path, buf.getvalue())

    def load_checkpoint(self, map_location: str | torch.device = "cpu") -> dict[str, Any]:
        f = self.checkpoint_path
        if not f.exists():
            raise UserError(f"no checkpoint in {self.path} (expected {CHECKPOINT})")
        if f.stat().st_size == 0:
            raise UserError(f"corrupt checkpoint {f}: the file is empty")
        try:
            state = torch.load(f, map_location=map_location, weights_only=True)
        except Exception as e:  # torch raises several types for truncated or foreign files
            raise UserError(f"corrupt checkpoint {f}: {one_line(e)}") from None
        if not isinstance(state, dict) or not isinstance(state.get("learner"), dict):
            raise UserError(f"corrupt checkpoint {f}: not an ampbench checkpoint (no 'learner' entry)")
        return state


def one_line(e: BaseException, limit: int = 300) -> str:
    """``Type: first line of the message`` (some exceptions have an empty message)."""
    lines = [ln.strip() for ln in str(e).splitlines() if ln.strip()]
    return f"{type(e).__name__}: {lines[0][:limit]}" if lines else type(e).__name__


def iso_time(t: float) -> str:
    """A time.time() value as ISO 8601 (UTC), stored beside the numeric times in meta.json."""
    from datetime import datetime, timezone

    return datetime.fromtimestamp(t, timezone.utc).isoformat(timespec="seconds")


def _shapes(tree: Any, prefix: str = "") -> dict[str, Any]:
    """Dotted key -> tensor shape (or value type) of a nested state dict, in its key order."""
    out: dict[str, Any] = {}
    if isinstance(tree, dict):
        for k, v in tree.items():
            out.update(_shapes(v, f"{prefix}{k}."))
    elif isinstance(tree, torch.Tensor):
        out[prefix[:-1]] = list(tree.shape)
    else:
        out[prefix[:-1]] = type(tree).__name__
    return out


def first_mismatch(expected: dict[str, Any], found: dict[str, Any], parts: str = "all") -> str | None:
    """The first key where a checkpoint's learner state differs from this run's learner in structure."""
    want, have = _shapes(expected), _shapes(found)
    if parts == "actor":
        keep = ("actor", "norm")
        want = {k: v for k, v in want.items() if k.split(".")[0] in keep}
        have = {k: v for k, v in have.items() if k.split(".")[0] in keep}
    for k, v in want.items():
        if k not in have:
            return f"key {k!r} is missing from the checkpoint"
        if v != have[k]:
            return f"key {k!r} has shape {have[k]} in the checkpoint, {v} in this run"
    extra = next((k for k in have if k not in want), None)
    return f"key {extra!r} of the checkpoint is unknown to this run's learner" if extra else None


def load_checked(module, state: dict[str, Any], path: Path, what: str, parts: str | None = None) -> None:
    """``module.load_state_dict(state)`` turning a structure mismatch into one line naming file and key."""
    try:
        module.load_state_dict(state) if parts is None else module.load_state_dict(state, parts=parts)
    except (KeyError, RuntimeError, ValueError, TypeError, AttributeError, IndexError) as e:
        where = first_mismatch(module.state_dict(), state, parts or "all") or one_line(e)
        raise UserError(f"checkpoint {path} does not fit this run's {what}: {where}") from None


def load_learner_state(learner, state: dict[str, Any], path: Path, parts: str = "all") -> None:
    """The learner's part of a checkpoint, loaded by :func:`load_checked`."""
    load_checked(learner, state["learner"], path, "learner (another algorithm or network size?)", parts)


# overrides that may differ between a run and its resume without changing what it trains
_RESUME_FREE = (
    "resume",
    "run_name",
    "log.progress",
    "run.allow_changes",
    "backend.device",
    "hydra.searchpath",
)


def _as_dict(overrides: list[str]) -> dict[str, str]:
    out = {}
    for o in overrides:
        k, _, v = o.partition("=")
        k = k.lstrip("+~")
        if not k.startswith(_RESUME_FREE):
            out[k] = v.strip("'\"")
    return out


def override_changes(stored: list[str], given: list[str]) -> list[str]:
    """``key: old -> new`` for every override a resume changes (added or dropped ones included)."""
    a, b = _as_dict(stored), _as_dict(given)
    return [
        f"{k}: {a.get(k, '(unset)')} -> {b.get(k, '(unset)')}"
        for k in sorted(set(a) | set(b))
        if a.get(k) != b.get(k)
    ]


def check_resume_overrides(store: RunStore, given: list[str] | None, allow: bool) -> list[str]:
    """The changes of a resume's overrides; UserError listing them unless ``allow``."""
    if given is None or "overrides" not in store.meta():
        return []
    changes = override_changes(store.meta()["overrides"], given)
    if changes and not allow:
        raise UserError(
            f"resume of {store.path} with overrides that differ from the run's: "
            f"{'; '.join(changes)} (pass --allow-changes or run.allow_changes=true to accept and record them)"
        )
    return changes


def resolve_folder(given: str | Path, runs_dir: str | Path = "runs") -> Path:
    """A folder as given, else the experiment/run of that name under ``runs_dir`` (as `ampbench ls` shows it).

    Unchanged when neither exists: the caller's own error names the value the user gave.
    """
    path = Path(given)
    if path.exists() or path.is_absolute():
        return path
    under = Path(runs_dir) / path
    return under if under.exists() else path

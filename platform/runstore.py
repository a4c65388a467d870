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

from ampbench.errors import UserError

STATUSES = ("running", "completed", "failed", "interrupted", "pruned")
CHECKPOINT = "checkpoints/last.pt"


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file and a rename."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    with open(tmp, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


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
            return [{k: float(v) for k, v in row.items() if k is not None and v not in ("", None)}
                    for row in reader]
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
            raise UserError(f"run folder {path} exists: pass resume=true to continue it, "
                            "or choose another experiment=")
        store.path.mkdir(parents=True, exist_ok=True)
        atomic_write_text(store.path / "config.yaml", OmegaConf.to_yaml(cfg, resolve=True))
        store.write_meta({"status": "running", "start_time": time.time(), **provenance})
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

    def set_status(self, status: str, error: str | None = None) -> None:
        assert status in STATUSES, status
        fields: dict[str, Any] = {"status": status}
        if status != "running":
            fields["end_time"] = time.time()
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
        try:
            return torch.load(f, map_location=map_location, weights_only=True)
        except Exception as e:  # torch raises several types for truncated or foreign files
            raise UserError(f"corrupt checkpoint {f}: {type(e).__name__}: {str(e).splitlines()[0][:200]}") from None

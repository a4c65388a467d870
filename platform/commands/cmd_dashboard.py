"""`ampbench dashboard`: optuna-dashboard for a sweep folder or a storage URL, on 127.0.0.1."""

from __future__ import annotations

from pathlib import Path

NAME = "dashboard"
HELP = "optuna-dashboard on 127.0.0.1 for a sweep folder or an Optuna storage URL"
HOST = "127.0.0.1"  # local only: the dashboard can edit studies and has no authentication


def add_arguments(parser) -> None:
    """Register the target (folder or URL) and the port."""
    parser.add_argument(
        "target", help="sweep folder (runs/sweeps/<study>) or storage URL (sqlite:///..., journal:<file>)"
    )
    parser.add_argument("--port", type=int, default=8080, help="port on 127.0.0.1 (default 8080)")


def storage_url(target: str) -> str:
    """The storage URL behind a sweep folder, or the target itself when it is a URL."""
    from ampbench.core.errors import UserError
    from ampbench.sweeps.storage import default_url, is_journal
    from ampbench.sweeps.worker import SPEC_FILE, read_spec, storage_with_secret

    if target.startswith("sqlite:///"):
        db = Path(target[len("sqlite:///") :].split("?")[0])
        if str(db) not in ("", ":memory:") and not db.is_file():  # SQLite would create an empty one
            raise UserError(f"{target}: no database file {db} (a typo? the dashboard does not create one)")
        return target
    if is_journal(target):
        path = Path(target[len("journal:") :]).expanduser()
        if not path.is_file():
            raise UserError(f"{target}: no journal file {path}")
        return target
    if "://" in target:
        return target
    folder = Path(target)
    if (folder / SPEC_FILE).is_file():
        return storage_with_secret(read_spec(folder)[1])
    if (folder / "study.db").is_file():
        return default_url(folder)
    raise UserError(f"{target} is neither a sweep folder (no {SPEC_FILE} or study.db) nor a storage URL")


def main(args) -> int:
    """Serve the dashboard until interrupted."""
    from ampbench.core.errors import UserError
    from ampbench.sweeps.storage import open_storage

    if not 0 < args.port < 65536:
        raise UserError(f"--port must be in 1..65535, got {args.port}")
    try:
        from optuna_dashboard import run_server
    except ImportError:
        raise UserError("optuna-dashboard is not installed (pip install 'ampbench[dashboard]')") from None
    storage = open_storage(storage_url(args.target))
    print(f"dashboard: http://{HOST}:{args.port}/ ({args.target})", flush=True)
    try:
        run_server(storage, host=HOST, port=args.port)
    except OSError as exc:
        raise UserError(f"cannot serve on {HOST}:{args.port}: {exc.strerror or exc}") from None
    except KeyboardInterrupt:
        pass
    return 0

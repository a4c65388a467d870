"""A 4-worker sweep against a real, throw-away PostgreSQL server (the storage of multi-machine sweeps)."""

from __future__ import annotations

import glob
import os
import pwd
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest
from optuna.trial import TrialState

from ampbench.sweeps.storage import engine_url
from tests.conftest import SWEEP_TRIAL

pytestmark = pytest.mark.filterwarnings("ignore::optuna.exceptions.ExperimentalWarning")

USER = "ampbench"
# The cheap real objective of test_sweep_runs.py (small SAC on Pendulum), a bit longer so that
# the killed worker is surely mid-training.
TRIAL = [*SWEEP_TRIAL, "total_env_steps=120"]


def pg_bin_dir() -> Path | None:
    """The folder holding initdb and pg_ctl: on PATH, else Debian's /usr/lib/postgresql/<N>/bin."""
    on_path = [shutil.which(name) for name in ("initdb", "pg_ctl")]
    if all(on_path):
        folder = Path(os.path.realpath(on_path[0])).parent
        if (folder / "pg_ctl").exists():
            return folder
    for folder in sorted(glob.glob("/usr/lib/postgresql/*/bin"), reverse=True):
        if all((Path(folder) / name).exists() for name in ("initdb", "pg_ctl", "createdb")):
            return Path(folder)
    return None


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def as_server_user(cmd: list[str]) -> list[str]:
    """initdb and postgres refuse to run as root: as root, run them as the unprivileged `nobody`."""
    if os.geteuid() != 0:
        return cmd
    runuser = shutil.which("runuser")
    if runuser is None:
        pytest.skip("PostgreSQL cannot run as root and runuser is missing to run it as nobody")
    return [runuser, "-u", "nobody", "--", *cmd]


@pytest.fixture
def postgres():
    """A PostgreSQL server on 127.0.0.1:<free port>, data in a temp folder, stopped afterwards.
    Yields (URL with password, password)."""
    pytest.importorskip("psycopg2", reason="psycopg2 missing: pip install -e '.[test]' (or '.[postgres]')")
    bin_dir = pg_bin_dir()
    if bin_dir is None:
        pytest.skip(
            "PostgreSQL binaries (initdb, pg_ctl) missing: scripts/install-test-deps.sh installs them as root"
        )
    if os.geteuid() == 0:
        try:
            nobody = pwd.getpwnam("nobody")
        except KeyError:
            pytest.skip("PostgreSQL cannot run as root and there is no `nobody` user to run it as")
    root = Path(tempfile.mkdtemp(prefix="ampbench-pg-"))  # not under pytest's 0700 root-owned tmp
    password = "pw-" + secrets.token_hex(12)
    pwfile, data, port = root / "pwfile", root / "data", free_port()
    pwfile.write_text(password + "\n")
    if os.geteuid() == 0:
        os.chown(root, nobody.pw_uid, nobody.pw_gid)
        os.chown(pwfile, nobody.pw_uid, nobody.pw_gid)
    pwfile.chmod(0o600)
    env = {**os.environ, "PGPASSWORD": password}

    def server(*cmd: str, timeout: float = 120) -> subprocess.CompletedProcess:
        return subprocess.run(
            as_server_user([str(bin_dir / cmd[0]), *cmd[1:]]),
            cwd=root,
            env=env,
            capture_output=True,
            text=True,
            timeout=timeout,
        )

    started = False
    try:
        made = server(
            "initdb",
            "-D",
            str(data),
            "-U",
            USER,
            f"--pwfile={pwfile}",
            "-A",
            "scram-sha-256",
            "--no-sync",
            "-E",
            "UTF8",
        )
        assert made.returncode == 0, made.stderr[-2000:]
        pwfile.unlink()
        # socket in the temp folder (nobody cannot write /var/run/postgresql); fsync off: a throw-away server
        opts = f"-h 127.0.0.1 -p {port} -k {root} -c fsync=off -c max_connections=60"
        up = server(
            "pg_ctl", "start", "-w", "-t", "60", "-D", str(data), "-l", str(root / "server.log"), "-o", opts
        )
        started = up.returncode == 0
        assert started, up.stdout[-2000:] + up.stderr[-2000:]
        db = server("createdb", "-h", "127.0.0.1", "-p", str(port), "-U", USER, "sweeps")
        assert db.returncode == 0, db.stderr[-2000:]
        # a bare postgresql:// as the docs write it (ampbench picks the installed driver)
        yield f"postgresql://{USER}:{password}@127.0.0.1:{port}/sweeps", password
    finally:
        if started:
            server("pg_ctl", "stop", "-D", str(data), "-m", "immediate", "-w", timeout=60)
        shutil.rmtree(root, ignore_errors=True)


def running_victim(study):
    """A RUNNING trial of a live worker that has reported (so it is mid-training), or None."""
    for t in study.get_trials(deepcopy=False):
        if t.state == TrialState.RUNNING and "worker_pid" in t.user_attrs and t.intermediate_values:
            return t
    return None


@pytest.mark.slow
def test_four_workers_on_postgres_survive_a_sigkill_and_keep_the_password_out(postgres, tmp_path):
    import optuna

    url, password = postgres
    folder = tmp_path / "sweep"
    cmd = [
        sys.executable,
        "-m",
        "ampbench.commands.cli",
        "sweep",
        "sweep=pendulum_smoke",
        f"sweep.folder={folder}",
        f"storage={url}",
        "workers=4",
        "sweep.n_trials=4",
        "sweep.heartbeat_interval=2",
        "sweep.grace_period=10",
        "sweep.max_retry=1",
        *TRIAL,
    ]
    env = {**os.environ, "PYTHONUNBUFFERED": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    proc = subprocess.Popen(
        cmd, cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    storage = optuna.storages.RDBStorage(engine_url(url))
    victim, deadline = None, time.time() + 300
    try:
        while victim is None and time.time() < deadline and proc.poll() is None:
            time.sleep(0.3)
            if not (folder / "sweep.yaml").exists():  # written once the study exists
                continue
            victim = running_victim(optuna.load_study(study_name="pendulum_smoke", storage=storage))
            if victim is not None:
                os.kill(victim.user_attrs["worker_pid"], signal.SIGKILL)
        out, err = proc.communicate(timeout=600)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert victim is not None, "no trial of a worker was seen RUNNING: " + err[-3000:]
    # the parent notices the dead worker and says so; the study still completes
    assert proc.returncode == 1 and "stopped abnormally" in err, out[-2000:] + err[-3000:]

    trials = optuna.load_study(study_name="pendulum_smoke", storage=storage).get_trials()
    states = {t.number: t.state for t in trials}
    assert set(states.values()) <= {TrialState.COMPLETE, TrialState.PRUNED, TrialState.FAIL}, states
    assert states[victim.number] == TrialState.FAIL
    for failed in (t for t in trials if t.state == TrialState.FAIL):  # every FAIL was retried with its params
        retries = [t for t in trials if t.system_attrs.get("failed_trial") == failed.number]
        assert len(retries) == 1 and retries[0].params == failed.params, (failed.number, states)
    finished = [t for t in trials if t.state in (TrialState.COMPLETE, TrialState.PRUNED)]
    assert len(finished) >= 4, states  # none lost: the budget of 4 ended COMPLETE or PRUNED
    assert all(t.user_attrs.get("run_dirs") for t in finished)

    # item 11: the password is in no file of the study (or anything the sweep wrote) and not on the console
    sweep_yaml = (folder / "sweep.yaml").read_text()
    assert f"{USER}:***@127.0.0.1" in sweep_yaml  # the storage is recorded, redacted
    files = [p for p in tmp_path.rglob("*") if p.is_file()]
    assert len(files) > 10 and any(p.name == "meta.json" for p in files)
    holding = [str(p) for p in files if password.encode() in p.read_bytes()]
    assert holding == []
    assert password not in out and password not in err


@pytest.mark.parametrize(
    "psycopg, psycopg2, url, expected",
    [
        (
            False,
            True,
            "postgresql://u:p@h/db",
            "postgresql+psycopg2://u:p@h/db",
        ),  # only the [postgres] extra's driver
        (True, True, "postgresql://u:p@h/db", "postgresql://u:p@h/db"),  # SQLAlchemy's default is there
        (False, True, "postgresql+pg8000://u@h/db", "postgresql+pg8000://u@h/db"),  # a named driver is kept
        (False, True, "sqlite:///x.db", "sqlite:///x.db"),
    ],
)
def test_bare_postgresql_url_uses_the_installed_driver(monkeypatch, psycopg, psycopg2, url, expected):
    import importlib.util

    present = {"psycopg": psycopg, "psycopg2": psycopg2}
    monkeypatch.setattr(importlib.util, "find_spec", lambda name: object() if present.get(name) else None)
    assert engine_url(url) == expected

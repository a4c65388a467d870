"""`ampbench dashboard` serves optuna-dashboard on 127.0.0.1 for a sweep folder or a storage URL."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import time
import urllib.request

import optuna
import pytest

pytest.importorskip("optuna_dashboard")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _get_studies(port: int, proc: subprocess.Popen, timeout: float = 60.0) -> dict:
    """Poll GET /api/studies until the server answers (or the process dies)."""
    deadline = time.time() + timeout
    while time.time() < deadline:
        if proc.poll() is not None:
            raise AssertionError(f"dashboard exited {proc.returncode}: {proc.stdout.read()}")
        try:
            with urllib.request.urlopen(f"http://127.0.0.1:{port}/api/studies", timeout=2) as r:
                return json.loads(r.read())
        except OSError:
            time.sleep(0.5)
    raise AssertionError("dashboard did not answer GET /api/studies")


@pytest.mark.parametrize("as_url", [False, True])
def test_dashboard_answers_api_studies(tmp_path, as_url):
    url = f"sqlite:///{tmp_path}/study.db"
    study = optuna.create_study(storage=url, study_name="toy_sweep", direction="maximize")
    study.set_metric_names(["task_reward last_fraction(0.2)"])
    study.optimize(lambda t: t.suggest_float("algo.actor_lr", 1e-5, 1e-2, log=True), n_trials=2)
    port = _free_port()
    target = url if as_url else str(tmp_path)
    proc = subprocess.Popen(
        [sys.executable, "-m", "ampbench.commands.cli", "dashboard", target, "--port", str(port)],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )
    try:
        body = _get_studies(port, proc)
    finally:
        proc.terminate()
        proc.wait(timeout=30)
    names = [s["study_name"] for s in body["study_summaries"]]
    assert names == ["toy_sweep"]


def test_dashboard_bad_target_exits_2(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "ampbench.commands.cli", "dashboard", str(tmp_path / "nope")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2
    assert proc.stderr.strip().startswith("ampbench: error:") and len(proc.stderr.strip().splitlines()) == 1

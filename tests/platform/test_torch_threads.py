"""run.torch_threads: torch's intra-op threads of a CPU run (builders.torch_threads)."""

import os
import subprocess
import sys

import pytest

from ampbench.composition.builders import torch_threads
from ampbench.composition.compose import compose_run
from ampbench.core.errors import UserError
from ampbench.core.threads import cpu_share, share_cores


def test_auto_is_two_sleeping_threads_one_spinning_or_omp_num_threads(monkeypatch):
    monkeypatch.delenv("OMP_NUM_THREADS", raising=False)
    monkeypatch.setattr("os.cpu_count", lambda: 2)
    monkeypatch.setenv("OMP_WAIT_POLICY", "passive")
    assert torch_threads(compose_run(["backend=mujoco"])) == 2
    monkeypatch.setattr("os.cpu_count", lambda: 1)
    assert torch_threads(compose_run(["backend=mujoco"])) == 1  # never more threads than cores
    monkeypatch.setattr("os.cpu_count", lambda: 2)
    for spinning in ("ACTIVE", None):  # a user's own policy, or a torch loaded without the command
        if spinning is None:
            monkeypatch.delenv("OMP_WAIT_POLICY")
        else:
            monkeypatch.setenv("OMP_WAIT_POLICY", spinning)
        assert torch_threads(compose_run(["backend=mujoco"])) == 1
    monkeypatch.setenv("OMP_NUM_THREADS", "2")
    assert torch_threads(compose_run(["backend=mujoco"])) is None  # torch follows the variable itself


def test_the_command_sets_passive_waiting_before_torch_loads_and_keeps_a_users_policy():
    """OpenMP reads OMP_WAIT_POLICY once, when torch loads: the `ampbench` module sets it first."""
    code = (
        "import os, sys; import ampbench.commands.cli; "
        "print(os.environ.get('OMP_WAIT_POLICY'), 'torch' in sys.modules)"
    )
    env = {k: v for k, v in os.environ.items() if k != "OMP_WAIT_POLICY"}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["PASSIVE", "False"]
    env["OMP_WAIT_POLICY"] = "ACTIVE"
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    assert out.stdout.split()[0] == "ACTIVE"


def test_an_explicit_value_wins_over_omp_num_threads(monkeypatch):
    monkeypatch.setenv("OMP_NUM_THREADS", "1")
    assert torch_threads(compose_run(["run.torch_threads=2"])) == 2


def test_negative_is_refused():
    with pytest.raises(UserError, match="run.torch_threads must be >= 0.*-1"):
        torch_threads(compose_run(["run.torch_threads=-1"]))


def test_runs_side_by_side_share_the_cores_one_to_two_threads_each(monkeypatch):
    monkeypatch.delenv("OMP_NUM_THREADS", raising=False)
    for cores, runs, share in ((2, 2, 1), (8, 2, 2), (6, 3, 2), (2, 4, 1), (16, 1, 2), (1, 1, 1)):
        monkeypatch.setattr("os.cpu_count", lambda: cores)
        assert cpu_share(runs) == share, (cores, runs)
    monkeypatch.setattr("os.cpu_count", lambda: 8)
    assert share_cores({}, 4) == {"OMP_NUM_THREADS": "2"}
    assert share_cores({}, 1) == {}  # a run alone picks its own threads
    monkeypatch.setenv("OMP_NUM_THREADS", "5")
    assert share_cores({}, 4) == {}  # the user's own setting, which the child inherits, wins

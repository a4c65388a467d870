"""run.torch_threads: torch's intra-op threads of a CPU run (builders.torch_threads)."""

import pytest

from ampbench.composition.builders import torch_threads
from ampbench.composition.compose import compose_run
from ampbench.core.errors import UserError


def test_auto_is_one_thread_or_omp_num_threads(monkeypatch):
    monkeypatch.delenv("OMP_NUM_THREADS", raising=False)
    assert torch_threads(compose_run(["backend=mujoco"])) == 1
    monkeypatch.setenv("OMP_NUM_THREADS", "2")
    assert torch_threads(compose_run(["backend=mujoco"])) is None  # torch follows the variable itself


def test_an_explicit_value_wins_over_omp_num_threads(monkeypatch):
    monkeypatch.setenv("OMP_NUM_THREADS", "1")
    assert torch_threads(compose_run(["run.torch_threads=2"])) == 2


def test_negative_is_refused():
    with pytest.raises(UserError, match="run.torch_threads must be >= 0.*-1"):
        torch_threads(compose_run(["run.torch_threads=-1"]))

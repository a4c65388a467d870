"""run.torch_threads: torch's intra-op threads of a CPU run (builders.torch_threads)."""

import os

import pytest

from ampbench.builders import torch_threads
from ampbench.compose import compose_run
from ampbench.errors import UserError


@pytest.fixture
def no_omp(monkeypatch):
    monkeypatch.delenv("OMP_NUM_THREADS", raising=False)


def test_a_run_alone_gets_every_core(no_omp):
    assert torch_threads(compose_run(["backend=mujoco"])) == len(os.sched_getaffinity(0))


def test_a_packed_run_keeps_torch_to_its_mujoco_threads(no_omp):
    # study=cpu_flat runs 2 at a time on 2 cores with backend.threads=1 each
    assert torch_threads(compose_run(["backend=mujoco", "backend.threads=1"])) == 1


def test_an_explicit_value_wins_over_omp_num_threads(monkeypatch):
    monkeypatch.setenv("OMP_NUM_THREADS", "1")
    assert torch_threads(compose_run(["run.torch_threads=3", "backend.threads=1"])) == 3
    assert torch_threads(compose_run(["backend.threads=1"])) is None   # auto: torch follows the variable


def test_negative_is_refused(no_omp):
    with pytest.raises(UserError, match="run.torch_threads must be >= 0.*-1"):
        torch_threads(compose_run(["run.torch_threads=-1"]))

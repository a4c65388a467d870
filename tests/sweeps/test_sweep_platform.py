"""What `ampbench sweep` hands the sweeps package (a SweepPlatform): each worker's GPU from the
launcher's round robin, and trial configs composed by the call passed in."""

from __future__ import annotations

import pytest
import torch
from omegaconf import OmegaConf

from ampbench.commands.cmd_sweep import sweep_platform
from ampbench.core.errors import UserError
from ampbench.sweeps.runner import launch_workers, worker_env
from ampbench.sweeps.space import parse_space
from ampbench.sweeps.trial import SweepPlatform, validate_space


def test_each_worker_sees_only_its_own_gpu(monkeypatch):
    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    monkeypatch.setattr(torch.cuda, "device_count", lambda: 3)  # what CUDA_VISIBLE_DEVICES=2,5,7 gives
    monkeypatch.setenv("CUDA_VISIBLE_DEVICES", "2,5,7")
    platform = sweep_platform()
    assert [worker_env(i, platform)["CUDA_VISIBLE_DEVICES"] for i in range(4)] == ["2", "5", "7", "2"]
    monkeypatch.setattr(torch.cuda, "device_count", lambda: 1)  # one GPU: the environment as it is
    assert worker_env(0, platform)["CUDA_VISIBLE_DEVICES"] == "2,5,7"


def test_cpu_workers_side_by_side_share_the_cores(monkeypatch):
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    monkeypatch.delenv("OMP_NUM_THREADS", raising=False)
    monkeypatch.setattr("os.cpu_count", lambda: 4)
    platform = sweep_platform()
    assert [worker_env(i, platform, 4)["OMP_NUM_THREADS"] for i in range(4)] == ["1"] * 4
    assert "OMP_NUM_THREADS" not in worker_env(0, platform, 1)  # a lone worker's trials take two


def test_worker_processes_run_the_platforms_worker_command(tmp_path):
    assert sweep_platform().worker_command[1:] == ("-m", "ampbench.commands.cmd_sweep")
    with pytest.raises(ValueError, match="no worker command"):
        launch_workers(tmp_path, 2, SweepPlatform(compose=OmegaConf.create, train=print))


def test_the_space_is_checked_with_the_compose_call_given():
    seen = []

    def compose(overrides):
        seen.append(list(overrides))
        return OmegaConf.create({"algo": {"gamma": 0.99}, "seed": 0})

    space = parse_space({"algo": {"gamma": {"type": "float", "low": 0.9, "high": 0.999}}})
    base = validate_space(space, ["algo=sac"], compose)
    assert base.algo.gamma == 0.99
    assert seen == [["algo=sac"], ["algo=sac", "algo.gamma=0.9"], ["algo=sac", "algo.gamma=0.999"]]
    with pytest.raises(UserError, match=r"sweep.params: 'algo.lr' is not a key of the trial config"):
        validate_space(parse_space({"algo.lr": {"type": "float", "low": 1e-4, "high": 1e-3}}), [], compose)

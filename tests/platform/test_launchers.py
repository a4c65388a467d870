"""GPU assignment of jobs and sweep workers (device counts simulated), launcher mapping."""

import pytest
from omegaconf import OmegaConf

from ampbench.composition.launchers import device_for_worker, hydra_launcher_overrides, job_device

EIGHT = [f"cuda:{i}" for i in range(8)]


def test_one_gpu_per_worker_round_robin():
    assert [device_for_worker(i, EIGHT) for i in range(8)] == EIGHT
    assert [device_for_worker(i, ["cuda:0", "cuda:1"]) for i in range(5)] == ["cuda:0", "cuda:1"] * 2 + [
        "cuda:0"
    ]
    assert device_for_worker(3, []) == "cpu"
    with pytest.raises(ValueError, match="-1"):
        device_for_worker(-1, EIGHT)


def test_job_device_spreads_only_parallel_auto_jobs():
    assert job_device("auto", "joblib", 5, EIGHT) == "cuda:5"
    assert job_device("auto", "slurm", 9, EIGHT) == "cuda:1"
    assert job_device("auto", "local", 5, EIGHT) == "auto"  # one after the other: same device
    assert job_device("cuda:3", "joblib", 5, EIGHT) == "cuda:3"  # an explicit device wins
    assert job_device("auto", "joblib", 5, ["cuda:0"]) == "auto"


def test_visible_devices_follow_cuda_visible_devices(monkeypatch):
    import torch

    import ampbench.composition.launchers as L

    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    monkeypatch.setattr(torch.cuda, "device_count", lambda: 3)  # what CUDA_VISIBLE_DEVICES=2,5,7 gives
    assert L.visible_gpus() == ["cuda:0", "cuda:1", "cuda:2"]
    assert L.job_device("auto", "joblib", 4) == "cuda:1"


def _launcher(**kw):
    base = dict(
        name="local",
        n_jobs=2,
        local_executor=False,
        partition=None,
        timeout_min=60,
        gpus_per_node=1,
        cpus_per_task=4,
        mem_gb=8,
    )
    return OmegaConf.create({"launcher": {**base, **kw}})


def test_launcher_group_maps_to_hydra_plugins():
    assert hydra_launcher_overrides(_launcher(), 3) == ["hydra/launcher=basic"]
    assert hydra_launcher_overrides(_launcher(name="joblib", n_jobs=8), 3) == [
        "hydra/launcher=joblib",
        "hydra.launcher.n_jobs=3",
    ]
    local = hydra_launcher_overrides(_launcher(name="slurm", local_executor=True), 2)
    assert local[0] == "hydra/launcher=submitit_local"
    cluster = hydra_launcher_overrides(_launcher(name="slurm", partition="gpu"), 2)
    assert cluster[0] == "hydra/launcher=submitit_slurm" and "hydra.launcher.partition=gpu" in cluster

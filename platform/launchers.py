"""Launching the jobs of one `ampbench run` through Hydra's multirun and launcher plugins.

Every command goes through Hydra's sweeper (also for a single seed: ``seed`` is always a
one-or-more element sweep), so run folders are named by Hydra's ``override_dirname`` of the
swept keys (``seed=3``, ``algo=ppo_amp,seed=0``) and launchers are Hydra's plugins:
``local`` = Hydra's basic launcher (in-process, one after the other), ``joblib`` =
hydra-joblib-launcher (parallel processes; one GPU per job where there are several),
``slurm`` = hydra-submitit-launcher (``launcher.local_executor=true`` uses submitit's local
executor, the same code path without a cluster).
"""

from __future__ import annotations

import sys
from pathlib import Path

import torch
from omegaconf import DictConfig

from ampbench.errors import UserError


def visible_gpus() -> list[str]:
    """CUDA devices this process may use, as torch device strings."""
    if not torch.cuda.is_available():
        return []
    return [f"cuda:{i}" for i in range(torch.cuda.device_count())]


def device_for_worker(index: int, gpus: list[str] | None = None) -> str:
    """Round-robin GPU of the ``index``-th job or sweep worker; ``cpu`` without GPUs."""
    gpus = visible_gpus() if gpus is None else gpus
    if index < 0:
        raise ValueError(f"worker index {index} must be >= 0")
    return gpus[index % len(gpus)] if gpus else "cpu"


def job_device(requested: str, launcher: str, index: int, gpus: list[str] | None = None) -> str:
    """The device of one job: ``auto`` jobs of a parallel launcher spread over the GPUs."""
    gpus = visible_gpus() if gpus is None else gpus
    if requested != "auto" or launcher == "local" or len(gpus) <= 1:
        return requested
    return device_for_worker(index, gpus)


def hydra_launcher_overrides(cfg: DictConfig, n_jobs: int) -> list[str]:
    """Our ``launcher=`` group -> Hydra's ``hydra/launcher`` plugin and its settings."""
    lc = cfg.launcher
    if lc.name == "local":
        return ["hydra/launcher=basic"]
    if lc.name == "joblib":
        return ["hydra/launcher=joblib", f"hydra.launcher.n_jobs={min(lc.n_jobs, n_jobs)}"]
    if lc.name == "slurm":
        _require("hydra_plugins.hydra_submitit_launcher", "launcher=slurm", "slurm")
        common = [f"hydra.launcher.timeout_min={lc.timeout_min}", f"hydra.launcher.cpus_per_task={lc.cpus_per_task}",
                  f"hydra.launcher.gpus_per_node={lc.gpus_per_node}", f"hydra.launcher.mem_gb={lc.mem_gb}"]
        if lc.local_executor:
            return ["hydra/launcher=submitit_local", *common]
        part = [f"hydra.launcher.partition={lc.partition}"] if lc.partition else []
        return ["hydra/launcher=submitit_slurm", *common, *part]
    raise UserError(f"unknown launcher {lc.name!r}: choose local, joblib or slurm")


def _require(module: str, what: str, extra: str) -> None:
    import importlib.util

    if importlib.util.find_spec(module) is None:
        raise UserError(f"{what} needs an optional dependency: pip install 'ampbench[{extra}]'")


def launch(job_overrides: list[str], fixed_keys: list[str], cfg0: DictConfig, n_jobs: int) -> None:
    """Run the sweep ``job_overrides`` (Hydra syntax, seed always swept) with Hydra's launcher."""
    from ampbench import hydra_job

    exp_dir = Path(cfg0.runs_dir) / cfg0.experiment
    exclude = "[" + ",".join(sorted(set(fixed_keys))) + "]"
    argv = ["ampbench", "--multirun", *job_overrides, *hydra_launcher_overrides(cfg0, n_jobs),
            f"hydra.sweep.dir={exp_dir}", "hydra.sweep.subdir=${hydra.job.override_dirname}",
            f"hydra.job.config.override_dirname.exclude_keys={exclude}",
            "hydra.output_subdir=null", "hydra.job.chdir=false",
            "hydra/job_logging=none", "hydra/hydra_logging=none"]
    saved = sys.argv
    sys.argv = argv
    try:
        hydra_job.main()
    finally:
        sys.argv = saved

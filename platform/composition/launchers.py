"""The one launch path of a job, and which of Hydra's launcher plugins runs the jobs of a run.

Every ``ampbench run`` goes through Hydra's sweeper (``ampbench.commands.hydra_job.launch``); the
``launcher=`` group picks Hydra's plugin: ``local`` = Hydra's basic launcher (in-process, one
after the other), ``joblib`` = hydra-joblib-launcher (parallel processes; one GPU per job where
there are several), ``slurm`` = hydra-submitit-launcher (``launcher.local_executor=true`` uses
submitit's local executor, the same code path without a cluster). Each job, a resume, a study's
run process and a sweep trial then compose and train through :func:`compose_job` /
:func:`train_job` here.
"""

from __future__ import annotations

from pathlib import Path

import torch
from omegaconf import DictConfig

from ampbench.core.errors import UserError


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
        common = [
            f"hydra.launcher.timeout_min={lc.timeout_min}",
            f"hydra.launcher.cpus_per_task={lc.cpus_per_task}",
            f"hydra.launcher.gpus_per_node={lc.gpus_per_node}",
            f"hydra.launcher.mem_gb={lc.mem_gb}",
        ]
        if lc.local_executor:
            return ["hydra/launcher=submitit_local", *common]
        part = [f"hydra.launcher.partition={lc.partition}"] if lc.partition else []
        return ["hydra/launcher=submitit_slurm", *common, *part]
    raise UserError(f"unknown launcher {lc.name!r}: choose local, joblib or slurm")


def _require(module: str, what: str, extra: str) -> None:
    import importlib.util

    if importlib.util.find_spec(module) is None:
        raise UserError(f"{what} needs an optional dependency: pip install 'ampbench[{extra}]'")


# -- one way to launch a job ------------------------------------------------------------------
# `run` (through Hydra's launchers), `resume`, the study's run processes (and, through
# compose_job, planning) go through these: a run folder's path is computed in run_dir_of only.


def with_default_scale(overrides: list[str]) -> list[str]:
    """Without CUDA and without an explicit scale=, use the small CPU settings."""
    if any(o.startswith("scale=") for o in overrides) or torch.cuda.is_available():
        return list(overrides)
    return list(overrides) + ["scale=cpu"]


def run_name_for(job: list[str], exclude: list[str] | tuple[str, ...]) -> str:
    """A run's folder name: its overrides except the excluded keys, sorted by key (``algo=ppo,seed=0``)."""
    items = {}
    for o in job:
        key, _, value = o.partition("=")
        key = key.lstrip("+~")
        if key not in exclude and not key.startswith("hydra."):
            items[key] = value
    return ",".join(f"{k}={items[k]}" for k in sorted(items))


def run_dir_of(cfg: DictConfig) -> Path:
    """The run folder of a composed job config: <runs_dir>/<experiment>/<run_name>."""
    if not cfg.run_name:
        raise UserError(f"experiment {cfg.experiment}: a run needs run_name= (its folder name)")
    return Path(cfg.runs_dir) / cfg.experiment / cfg.run_name


def compose_job(overrides: list[str], resume: bool = False, default_scale: bool = True) -> DictConfig:
    """The typed config of one job (default scale applied unless told not to, resume set as asked)."""
    from ampbench.composition.compose import compose_run

    overrides = with_default_scale(overrides) if default_scale else list(overrides)
    overrides = [o for o in overrides if not o.startswith("resume=")]
    return compose_run(overrides + (["resume=true"] if resume else []))


def train_job(
    overrides: list[str],
    resume: bool = False,
    run_dir: Path | None = None,
    callbacks=(),
    quiet: bool = False,
    cfg: DictConfig | None = None,
    default_scale: bool = True,
) -> str:
    """Compose and train one job into its folder (``run_dir`` for a folder moved elsewhere).

    ``cfg``: the config Hydra's launcher already composed from these overrides (not composed
    twice). ``default_scale=False``: the overrides as given (a resume, a sweep trial). Returns
    the run's final status; the run's own exceptions propagate (marked first).
    """
    from ampbench.core.runstore import RunStore
    from ampbench.composition.train import train_run

    # recorded with the scale it ran at: a resume elsewhere composes the same config
    overrides = [o for o in overrides if not o.startswith("resume=")]
    overrides = with_default_scale(overrides) if default_scale else overrides
    cfg = cfg if cfg is not None else compose_job(overrides, resume=resume, default_scale=default_scale)
    run_dir = Path(run_dir) if run_dir is not None else run_dir_of(cfg)
    train_run(cfg, run_dir, callbacks=callbacks, quiet=quiet, overrides=overrides)
    return RunStore(run_dir).meta().get("status", "failed")


def resume_job(run_dir: Path, quiet: bool = False) -> str:
    """Continue a run folder from its last checkpoint with the overrides its meta.json recorded."""
    from ampbench.core.runstore import RunStore

    meta = RunStore(run_dir).meta()
    if not meta:
        raise UserError(f"cannot resume {run_dir}: no run there (meta.json missing)")
    # exactly the recorded overrides: the run already ran at its scale (no default added here)
    return train_job(
        list(meta.get("overrides", [])), resume=True, run_dir=Path(run_dir), quiet=quiet, default_scale=False
    )

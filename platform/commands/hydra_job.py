"""`ampbench run`'s jobs through Hydra's multirun: :func:`launch` starts Hydra's sweeper and
launcher plugin, which run the task function :func:`main` once per job."""

from __future__ import annotations

import sys
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf
from rich.console import Console

from ampbench.composition import schema
from ampbench.composition.compose import CONFIG_DIR
from ampbench.composition.launchers import (
    hydra_launcher_overrides,
    job_device,
    run_dir_of,
    run_name_for,
    train_job,
)
from ampbench.core.plugins import load_plugins
from ampbench.core.runstore import RunStore

load_plugins()  # joblib / submitit jobs run in fresh processes
schema.register()


# An absolute path: relative paths would make Hydra look for a module ampbench.config.
@hydra.main(config_path=str(CONFIG_DIR), config_name="config", version_base=None)
def main(cfg: DictConfig) -> str:
    """Train one job into its run folder (launchers.run_dir_of); returns its final status."""
    hc = HydraConfig.get()
    task = list(hc.overrides.task)
    extra = [f"run_name='{run_name_for(task, list(hc.job.config.override_dirname.exclude_keys))}'"]
    device = job_device(cfg.backend.device, cfg.launcher.name, hc.job.num or 0)
    if device != cfg.backend.device:
        extra.append(f"backend.device={device}")
    OmegaConf.set_struct(cfg, False)
    cfg.run_name = extra[0].split("=", 1)[1].strip("'")
    cfg.backend.device = device
    OmegaConf.set_struct(cfg, True)
    run_dir = run_dir_of(cfg)
    console = Console(stderr=True)
    console.print(f"[bold]run[/] {run_dir}", highlight=False)
    # a plugin's yaml options come through hydra.searchpath: resume and eval need it too
    searchpath = [o for o in hc.overrides.hydra if o.startswith("hydra.searchpath")]
    try:
        train_job(task + searchpath + extra, cfg=cfg)
    except KeyboardInterrupt:
        raise
    except Exception as e:  # recorded as `failed` in meta.json; the other jobs go on
        console.print(f"[red]ampbench: run {run_dir} failed: {type(e).__name__}: {e}", highlight=False)
    return RunStore(run_dir).meta().get("status", "failed")


def launch(job_overrides: list[str], fixed_keys: list[str], cfg0: DictConfig, n_jobs: int) -> None:
    """Run the sweep ``job_overrides`` (Hydra syntax, seed always swept) with Hydra's launcher."""
    exp_dir = Path(cfg0.runs_dir) / cfg0.experiment
    exclude = "[" + ",".join(sorted(set(fixed_keys))) + "]"
    argv = [
        "ampbench",
        "--multirun",
        *job_overrides,
        *hydra_launcher_overrides(cfg0, n_jobs),
        f"hydra.sweep.dir={exp_dir}",
        "hydra.sweep.subdir=${hydra.job.override_dirname}",
        f"hydra.job.config.override_dirname.exclude_keys={exclude}",
        "hydra.output_subdir=null",
        "hydra.job.chdir=false",
        "hydra/job_logging=none",
        "hydra/hydra_logging=none",
    ]
    saved = sys.argv
    sys.argv = argv
    try:
        main()
    finally:
        sys.argv = saved

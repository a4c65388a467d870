"""The task function Hydra's launchers run, once per job of an `ampbench run` sweep."""

from __future__ import annotations

from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf
from rich.console import Console

from ampbench import schema
from ampbench.plugins import load_plugins
from ampbench.compose import CONFIG_DIR

load_plugins()  # joblib / submitit jobs run in fresh processes
schema.register()


# An absolute path: relative paths would make Hydra look for a module ampbench.config.
@hydra.main(config_path=str(CONFIG_DIR), config_name="config", version_base=None)
def main(cfg: DictConfig) -> str:
    """Train one job into runs/<experiment>/<override_dirname>; returns its final status."""
    from ampbench.launchers import job_device
    from ampbench.runstore import RunStore
    from ampbench.train import train_run

    hc = HydraConfig.get()
    run_dir = Path(cfg.runs_dir) / cfg.experiment / hc.job.override_dirname
    OmegaConf.set_struct(cfg, False)
    cfg.run_name = hc.job.override_dirname
    cfg.backend.device = job_device(cfg.backend.device, cfg.launcher.name, hc.job.num or 0)
    OmegaConf.set_struct(cfg, True)
    console = Console(stderr=True)
    console.print(f"[bold]run[/] {run_dir}", highlight=False)
    try:
        # a plugin's yaml options come through hydra.searchpath: resume and eval need it too
        searchpath = [o for o in hc.overrides.hydra if o.startswith("hydra.searchpath")]
        train_run(cfg, run_dir, overrides=list(hc.overrides.task) + searchpath)
    except KeyboardInterrupt:
        raise
    except Exception as e:  # recorded as `failed` in meta.json; the other jobs go on
        console.print(f"[red]ampbench: run {run_dir} failed: {type(e).__name__}: {e}", highlight=False)
    return RunStore(run_dir).meta().get("status", "failed")

"""Go2Env's setup checks and scene building (MJCF compiled per terrain), kept apart from the task code."""

from __future__ import annotations

import torch

from ampbench.envs.config import BackendConfig, EnvConfig, TerrainConfig
from ampbench.envs.go2 import model as M
from ampbench.envs.go2 import robot
from ampbench.envs.terrain import WaveTerrain, validate

OBS_EXTRA = {"last_action": robot.NUM_JOINTS, "base_lin_vel": 3, "base_ang_vel": 3}


def check_config(cfg: EnvConfig, num_envs: int) -> None:
    """Raise ValueError for settings the env cannot run with."""
    if cfg.name != "go2":
        raise ValueError(f"Go2Env needs env.name='go2', got {cfg.name!r}")
    if not isinstance(num_envs, int) or num_envs <= 0:
        raise ValueError(f"num_envs must be a positive integer, got {num_envs!r}")
    if cfg.max_episode_steps <= 0:
        raise ValueError(f"env.max_episode_steps must be positive, got {cfg.max_episode_steps}")
    for name in ("added_base_mass", "pd_gain_factor", "friction"):
        lo, hi = getattr(cfg.randomization, name)
        if not lo <= hi:
            raise ValueError(f"env.randomization.{name} must be [low, high] with low <= high, got {[lo, hi]}")
    unknown = [k for k in cfg.obs_extra if k not in OBS_EXTRA]
    if unknown:
        raise ValueError(f"unknown env.obs_extra entries {unknown} (expected some of {list(OBS_EXTRA)})")


def build_scene(terrain: TerrainConfig, backend: BackendConfig, device: torch.device):
    """(compiled MjModel, WaveTerrain or None) for a terrain config."""
    validate(terrain)
    solver = M.SolverOptions(backend.iterations, backend.ls_iterations, backend.cone, backend.integrator)
    if terrain.name == "flat":
        return M.compile_model(M.build_spec(), solver), None
    wave = WaveTerrain(terrain, device)
    heights, size = wave.heightfield()
    return M.compile_model(M.build_spec(heights, size), solver), wave

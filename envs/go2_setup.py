"""Go2Env's setup checks and scene building (MJCF compiled per terrain), kept apart from the task code."""

from __future__ import annotations

import warnings

import torch

from ampbench.envs.config import STANDARD_RANDOMIZED, BackendConfig, EnvConfig, TerrainConfig
from ampbench.envs.go2 import model as go2_model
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
    for name in STANDARD_RANDOMIZED:
        lo, hi = getattr(cfg.randomization, name)
        if not lo <= hi:
            raise ValueError(f"env.randomization.{name} must be [low, high] with low <= high, got {[lo, hi]}")
    if len(cfg.action_scale) != len(robot.JOINT_TYPES) or not all(x > 0 for x in cfg.action_scale):
        raise ValueError(
            f"env.action_scale must be {len(robot.JOINT_TYPES)} positive values "
            f"{robot.JOINT_TYPES}, got {list(cfg.action_scale)}"
        )
    unknown = [k for k in cfg.obs_extra if k not in OBS_EXTRA]
    if unknown:
        raise ValueError(f"unknown env.obs_extra entries {unknown} (expected some of {list(OBS_EXTRA)})")


def action_scale_per_joint(cfg: EnvConfig, device) -> torch.Tensor:
    """[12] rad per unit action: ``env.action_scale`` (hip, thigh, calf) spread over the joints."""
    per_type = torch.tensor(cfg.action_scale, dtype=torch.float32, device=device)
    return per_type[torch.as_tensor(robot.JOINT_TYPE_INDEX, device=device)]


def std_floor_ranges(scale: torch.Tensor) -> torch.Tensor:
    """[12] each joint's range as the "minimum normalised std" multiplies it (``env.action_joint_range``).

    As in Escontrela et al.'s AMP code the floor is min_std x the joint's range in radians, applied
    to the std of the action itself; their action scale was 0.25 rad, so the range is rescaled by
    0.25 / scale to keep each floor's size in radians of PD target at any ``env.action_scale``.
    """
    joint_range = torch.as_tensor(robot.JOINT_RANGE, dtype=torch.float32, device=scale.device)
    return joint_range * (robot.STD_FLOOR_ACTION_SCALE / scale)


def reference_action_extent(motion_lib, default_pose: torch.Tensor, scale: torch.Tensor) -> torch.Tensor:
    """[12] largest |action| that commands a joint to an angle of the reference clips (PD sag not counted)."""
    lo, hi = (x.to(default_pose.device) for x in motion_lib.joint_pos_bounds)
    return torch.maximum((lo - default_pose).abs(), (hi - default_pose).abs()) / scale


def warn_if_clips_unreachable(motion_lib, default_pose: torch.Tensor, scale: torch.Tensor) -> None:
    """Warn when the action box cannot command the clips' joint angles: imitation is then impossible."""
    extent = reference_action_extent(motion_lib, default_pose, scale)
    worst = int(extent.argmax())
    if float(extent[worst]) > 1.0:
        warnings.warn(
            f"the action box (env.action_scale) cannot reach the reference clips: "
            f"{robot.JOINT_NAMES[worst]} needs |action| {float(extent[worst]):.2f} > 1 "
            f"(the discriminator will separate policy from clips); raise env.action_scale"
        )


def build_scene(terrain: TerrainConfig, backend: BackendConfig, device: torch.device):
    """(compiled MjModel, WaveTerrain or None) for a terrain config."""
    validate(terrain)
    solver = go2_model.SolverOptions(
        backend.iterations, backend.ls_iterations, backend.cone, backend.integrator
    )
    if terrain.name == "flat":
        return go2_model.compile_model(go2_model.build_spec(), solver), None
    planes = terrain.contact == "surface"
    if terrain.name == "author":  # the paper author's tile grid (envs/terrain_author.py)
        from ampbench.envs.terrain_author import AuthorTerrain

        grid = AuthorTerrain(terrain, device)
        spec = go2_model.build_spec(*grid.heightfield(), surface_planes=planes)
        return go2_model.compile_model(spec, solver), grid
    wave = WaveTerrain(terrain, device)
    heights, size = wave.heightfield()
    return go2_model.compile_model(go2_model.build_spec(heights, size, surface_planes=planes), solver), wave

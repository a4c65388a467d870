"""Typed config schemas of environments, terrains, motions and physics backends."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional


@dataclass
class RewardScales:
    """Task reward scales (paper table); each term is multiplied by the control dt."""

    tracking_lin_vel_x: float = 240.0
    lin_vel_z: float = -15.0
    ang_vel_xy: float = -1.0
    ang_vel_z: float = -5.0
    base_height: float = -2.0
    collision: float = -1.0
    feet_contact_forces: float = -2.0
    dof_acc: float = -2.5e-7
    dof_pos_limits: float = -4.0
    torques: float = -5e-5
    feet_air_time: float = (
        0.0  # legged_gym's sum of (air time - 0.5 s) at each foot's landing; off in the paper
    )


# the quantities every randomised reset draws, each a [low, high] range of RandomizationConfig
STANDARD_RANDOMIZED = ("added_base_mass", "pd_gain_factor", "friction")


@dataclass
class RandomizationConfig:
    enabled: bool = True
    added_base_mass: list[float] = field(default_factory=lambda: [-1.0, 1.0])
    pd_gain_factor: list[float] = field(default_factory=lambda: [0.9, 1.1])
    friction: list[float] = field(default_factory=lambda: [0.25, 1.75])
    # legged_gym's options (envs/options.py); null / empty keeps the settings above
    kp_factor: Optional[list[float]] = None  # Kp multiplier range, drawn per joint (replaces pd_gain_factor)
    kd_factor: Optional[list[float]] = None  # Kd multiplier range, drawn per joint, apart from Kp
    robot_friction: Optional[list[float]] = None  # friction of the robot's geoms: range of the buckets
    robot_friction_buckets: int = 64  # legged_gym: values drawn once, each world picks one
    friction_combine: str = "average"  # contact friction from (ground, robot): average | max | multiply
    # quantities drawn once per world at creation instead of at every reset (legged_gym's shape/body
    # props): any of added_base_mass, pd_gain_factor, friction, robot_friction, kp_factor, kd_factor
    at_creation: list[str] = field(default_factory=list)  # drawn once per world at creation, not per reset


@dataclass
class ObsNoiseConfig:
    """legged_gym's uniform observation noise: U(-1, 1) x level x scale x the term's observation scale."""

    level: float = 0.0  # 0 = off (legged_gym add_noise / noise_level)
    lin_vel: float = 0.0  # m/s (obs_extra base_lin_vel)
    ang_vel: float = 0.0  # rad/s (obs_extra base_ang_vel)
    gravity: float = 0.0  # projected gravity
    joint_pos: float = 0.0  # rad
    joint_vel: float = 0.0  # rad/s
    height_scan: float = 0.0  # m (height_scan)


@dataclass
class EnvConfig:
    """``env=go2`` (the paper's task) or ``env=gym`` (any gymnasium id, for validating learners)."""

    name: str = "go2"
    id: str = ""  # gym: gymnasium id, e.g. Pendulum-v1
    num_envs: int = 1  # worlds stepped at once; each learner's default: algo_overrides/<algo>.yaml
    max_episode_steps: int = 1000  # go2: time limit in control steps (truncation)
    # --- go2 task ---
    tracking_sigma: float = 0.25
    base_height_target: Optional[float] = None  # None -> reference clips' mean base height
    contact_force_limit: float = 100.0
    soft_dof_pos_limit: float = 0.9
    command_margin: float = 0.1  # m/s added on both sides of the clips' speed range
    reset_from_motion: bool = True  # reference-state initialisation
    # PD target = default pose + scale x action, action in [-1, 1]; rad per joint type (hip, thigh,
    # calf). The box must hold the reference clips' joint angles with room for the PD sag under load:
    # legged-gym's 0.25 reaches only 0.25 rad and leaves the clips unreachable (docs/results.md).
    action_scale: list[float] = field(default_factory=lambda: [0.5, 1.5, 1.0])
    obs_extra: list[str] = field(default_factory=list)  # e.g. [last_action, base_lin_vel, base_ang_vel]
    termination_height: float = 0.15
    termination_tilt: float = 0.8  # max |projected gravity xy| before termination
    command_range: list[float] = field(
        default_factory=lambda: [0.3, 1.6]
    )  # m/s, used without a motion library
    reset_noise: float = 0.1  # rad: joint noise of default-pose resets (no motion library)
    joint_vel_obs_scale: float = 0.05  # observation scale of joint velocities (legged-gym convention)
    explode_velocity: float = 100.0  # |qvel| above this (or NaN) marks a world as exploded: reset, counted
    rewards: RewardScales = field(default_factory=RewardScales)
    randomization: RandomizationConfig = field(default_factory=RandomizationConfig)
    # --- legged_gym's options (envs/options.py; docs/reproducing.md "preset=author_code") ---
    episode_length_s: Optional[float] = None  # episode length in seconds; replaces max_episode_steps
    command_from_clips: bool = True  # false: command_range even with a motion library
    command_resample_s: Optional[float] = None  # also resample the command every N seconds in an episode
    command_obs_scale: float = 1.0  # the command's observation scale
    lin_vel_obs_scale: float = 1.0  # observation scale of obs_extra base_lin_vel
    ang_vel_obs_scale: float = 1.0  # observation scale of obs_extra base_ang_vel
    noise: ObsNoiseConfig = field(default_factory=ObsNoiseConfig)
    # legged_gym's height scan: clip(base z - offset - ground height, -1, 1) x obs scale at a grid of
    # points around the base, rotated by its yaw; appended to the observation
    height_scan: bool = False  # append the height scan to the observation
    height_scan_x: list[float] = field(
        default_factory=lambda: [round(-0.8 + 0.1 * i, 1) for i in range(17)]
    )  # m, base frame
    height_scan_y: list[float] = field(
        default_factory=lambda: [round(-0.5 + 0.1 * i, 1) for i in range(11)]
    )  # m, base frame
    height_scan_offset: float = 0.5  # m subtracted from the base height (legged_gym)
    height_obs_scale: float = 5.0  # observation scale of the scan (legged_gym)
    termination_contacts: list[str] = field(
        default_factory=lambda: ["base", "thigh"]
    )  # of base|thigh|calf|foot
    termination_contact_force: float = 1.0  # N: contact above this on a named body ends the episode
    only_positive_rewards: bool = False  # clip the summed task reward at 0 (legged_gym)
    push_interval_s: Optional[float] = None  # random pushes: base xy velocity set to U(-max, max) every N s
    push_max_vel: float = 1.0  # m/s


@dataclass
class TerrainConfig:
    name: str = "flat"  # flat | wave
    curriculum: bool = False
    levels: int = 6  # wave levels, surface height range from 0 (level 0) to max_height
    max_height: float = 0.03  # m: highest minus lowest point of the top level's surface
    wavelength: list[float] = field(default_factory=lambda: [0.4, 2.0])
    promote_threshold: float = 0.6  # share of the max tracking reward to move up
    demote_threshold: float = 0.3  # below this share a world moves down (0 = never)
    tile_size: float = 4.0  # m: width (across y) of one (level, column) strip
    strip_length: float = 52.0  # m: strip length along +x, the walking direction (envs/terrain.py)
    in_observation: bool = False  # terrain parameters appended to the observation
    dof_pos_limits_scale: Optional[float] = None  # paper: -2 on terrain runs
    columns: int = 4  # wave: tiles per level, wavelengths log-spaced over `wavelength`
    resolution: float = 0.05  # wave: heightfield sample spacing (m)
    spawn_jitter: float = 1.0  # wave: spawn up to this far (m) from the strip's spawn point in x and y
    # hfield: the robot meets MuJoCo's heightfield prisms, whose side walls push landing feet sideways
    contact: str = "surface"  # surface (a tangent plane per robot geom) | hfield: envs/surface_planes.py


@dataclass
class MotionConfig:
    name: str = "walk_trot"
    clips: list[str] = field(default_factory=lambda: ["walk", "trot"])
    weights: list[float] = field(default_factory=lambda: [1.0, 1.0])


@dataclass
class BackendConfig:
    name: str = "auto"  # auto | mujoco | mjwarp
    device: str = "auto"  # auto | cpu | cuda | cuda:N (mjwarp on cpu = slow, for tests)
    threads: int = 0  # mujoco C: worker threads (0 = all cores)
    nconmax: int = 0  # mjwarp: contacts per world (0 = model default)
    njmax: int = 0
    cuda_graph: bool = True
    # The task code around the physics on the CPU compiled ahead of time (Dynamo capture, AOTInductor
    # C++ packages called without Python wrappers: platform/core/cpu_aot.py), where CUDA uses graphs
    # instead (a CUDA env refuses it). Off by default: the first env of each size compiles for about a
    # minute and a half (the packages are cached on disk: later processes load them in 3-4 s), and a
    # training run's task code is under a tenth of its time (docs/results.md, "CPU: env and physics").
    compile: bool = False  # CPU: compile the env's task code (first env of a size: ~1.5 min, then cached)
    # Solver options applied to the compiled model (both backends; speed knobs, parity-tested).
    iterations: int = 10
    ls_iterations: int = 20
    cone: str = "pyramidal"  # pyramidal | elliptic
    integrator: str = "Euler"  # Euler | implicitfast

"""legged_gym's environment options as small pure functions, and their per-env setup.

Each function is (state, params) -> tensor with one row per world; :class:`LeggedGymOptions` holds
the preallocated parameters Go2Env's hooks pass them, built once so the step and reset stay free of
host syncs and allocations of fixed addresses (the CUDA-graph path). Options left at their
defaults build nothing and the env's hooks are skipped.
"""

from __future__ import annotations

import math

import torch

from ampbench.envs.config import EnvConfig
from ampbench.envs.go2 import model as go2_model
from ampbench.envs.go2 import robot

SENSOR_GROUPS = {
    "foot": go2_model.SENSOR_FOOT,
    "thigh": go2_model.SENSOR_THIGH,
    "calf": go2_model.SENSOR_CALF,
    "base": go2_model.SENSOR_BASE,
}
DRAWN = ("added_base_mass", "pd_gain_factor", "friction", "robot_friction", "kp_factor", "kd_factor")
COMBINE = ("average", "max", "multiply")


def episode_steps(cfg: EnvConfig, control_dt: float) -> int:
    """Episode length in control steps: ceil(episode_length_s / dt) as legged_gym, else max_episode_steps."""
    if cfg.episode_length_s is None:
        return cfg.max_episode_steps
    return int(math.ceil(cfg.episode_length_s / control_dt))


def seconds_to_steps(seconds: float | None, control_dt: float) -> int:
    """An interval in seconds as whole control steps (legged_gym: int(s / dt)); 0 = off."""
    return 0 if seconds is None else max(int(seconds / control_dt), 1)


def check_options(cfg: EnvConfig) -> None:
    """Raise ValueError naming the bad key for option values the env cannot run with."""
    r = cfg.randomization
    for name in ("kp_factor", "kd_factor", "robot_friction"):
        v = getattr(r, name)
        if v is not None and (len(v) != 2 or not v[0] <= v[1]):
            raise ValueError(f"env.randomization.{name} must be [low, high] with low <= high, got {list(v)}")
    if r.robot_friction_buckets < 1:
        raise ValueError(
            f"env.randomization.robot_friction_buckets must be >= 1, got {r.robot_friction_buckets}"
        )
    if r.friction_combine not in COMBINE:
        raise ValueError(
            f"unknown env.randomization.friction_combine {r.friction_combine!r} "
            f"(expected one of {list(COMBINE)})"
        )
    bad = [k for k in r.at_creation if k not in DRAWN]
    if bad:
        raise ValueError(
            f"unknown env.randomization.at_creation entries {bad} (expected some of {list(DRAWN)})"
        )
    bad = [k for k in cfg.termination_contacts if k not in SENSOR_GROUPS]
    if bad:
        raise ValueError(
            f"unknown env.termination_contacts entries {bad} (expected some of {list(SENSOR_GROUPS)})"
        )
    for key in ("episode_length_s", "command_resample_s", "push_interval_s"):
        v = getattr(cfg, key)
        if v is not None and not v > 0:
            raise ValueError(f"env.{key} must be positive or null, got {v}")


# ----- observation -----
def noise_vector(cfg: EnvConfig, layout: list[tuple[str, int]], device) -> torch.Tensor | None:
    """[obs_dim] half-widths of the uniform noise per obs slot (legged_gym's noise_scale_vec); None = off."""
    n = cfg.noise
    if n.level == 0:
        return None
    per_term = {
        "base_lin_vel": n.lin_vel * cfg.lin_vel_obs_scale,
        "base_ang_vel": n.ang_vel * cfg.ang_vel_obs_scale,
        "gravity": n.gravity,
        "joint_pos": n.joint_pos,
        "joint_vel": n.joint_vel * cfg.joint_vel_obs_scale,
        "height_scan": n.height_scan * cfg.height_obs_scale,
    }
    parts = [torch.full((dim,), per_term.get(name, 0.0) * n.level) for name, dim in layout]
    return torch.cat(parts).to(device)


def uniform_noise(obs: torch.Tensor, half_width: torch.Tensor, rng: torch.Generator) -> torch.Tensor:
    """obs + U(-1, 1) x half_width per slot."""
    return obs + (2 * torch.rand(obs.shape, generator=rng, device=obs.device) - 1) * half_width


def scan_points(cfg: EnvConfig, device) -> torch.Tensor:
    """[P, 2] base-frame xy of the height-scan grid, x-major (legged_gym's meshgrid order)."""
    x = torch.tensor(cfg.height_scan_x, dtype=torch.float32)
    y = torch.tensor(cfg.height_scan_y, dtype=torch.float32)
    gx, gy = torch.meshgrid(x, y, indexing="ij")
    return torch.stack((gx.flatten(), gy.flatten()), -1).to(device)


def yaw_of(quat: torch.Tensor) -> torch.Tensor:
    """[N] yaw angle of w-first quaternions."""
    w, x, y, z = quat.unbind(-1)
    return torch.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def height_scan(
    base_pos: torch.Tensor, base_quat: torch.Tensor, points: torch.Tensor, ground, offset: float, scale: float
) -> torch.Tensor:
    """[N, P] clip(base z - offset - ground height at the yaw-rotated points, -1, 1) x scale."""
    yaw = yaw_of(base_quat)
    c, s = torch.cos(yaw)[:, None], torch.sin(yaw)[:, None]
    px, py = points[:, 0], points[:, 1]
    xy = torch.stack((c * px - s * py, s * px + c * py), -1) + base_pos[:, None, :2]
    h = (
        ground(xy.reshape(-1, 2)).reshape(xy.shape[:2])
        if ground is not None
        else torch.zeros_like(xy[..., 0])
    )
    return (base_pos[:, 2:3] - offset - h).clamp(-1.0, 1.0) * scale


# ----- step -----
def contact_terminated(sensor: torch.Tensor, index: torch.Tensor, force: float) -> torch.Tensor:
    """[N] some named body's contact force is above ``force``."""
    return (sensor[:, index] > force).any(-1)


def due(steps: torch.Tensor, every: int) -> torch.Tensor:
    """Worlds whose step counter is a multiple of ``every`` (legged_gym's resampling and push rule)."""
    return steps % every == 0


def only_positive(reward: torch.Tensor) -> torch.Tensor:
    """The summed reward clipped at 0."""
    return reward.clamp_min(0.0)


def pushed_velocity(
    qvel: torch.Tensor, push: torch.Tensor, max_vel: float, rng: torch.Generator
) -> torch.Tensor:
    """qvel with the base's world xy velocity set to U(-max, max) where ``push`` [N] (or 0-d flag) is set."""
    new = qvel.clone()
    v = (2 * torch.rand(qvel.shape[0], 2, generator=rng, device=rng.device) - 1) * max_vel
    new[:, :2] = v.to(qvel.device, qvel.dtype)
    return torch.where(push.reshape(-1, 1) if push.dim() else push, new, qvel)


# ----- randomisation -----
def bucketed(values: torch.Tensor, n: int, rng: torch.Generator) -> torch.Tensor:
    """[n] values picked uniformly from the buckets ``values`` [B] (legged_gym's friction buckets)."""
    idx = torch.randint(0, values.shape[0], (n,), generator=rng, device=values.device)
    return values[idx]


def combine_friction(ground: torch.Tensor, robot_: torch.Tensor, mode: str) -> torch.Tensor:
    """Contact friction of a (ground, robot) pair: average (PhysX's default), max (MuJoCo's) or multiply."""
    if mode == "average":
        return 0.5 * (ground + robot_)
    if mode == "max":
        return torch.maximum(ground, robot_)
    return ground * robot_


def pd_gain_factors(kp: torch.Tensor, kd: torch.Tensor) -> torch.Tensor:
    """[N, 2, 12] per-joint (Kp, Kd) multipliers as the backends' gain-factor argument."""
    return torch.stack((kp, kd), 1)


def obs_layout(cfg: EnvConfig, terrain_obs: bool) -> list[tuple[str, int]]:
    """(name, width) of each slot group of Go2Env's observation, in order."""
    from ampbench.envs.go2_setup import OBS_EXTRA

    layout = [
        ("command", 1),
        ("joint_pos", robot.NUM_JOINTS),
        ("joint_vel", robot.NUM_JOINTS),
        ("gravity", 3),
    ]
    layout += [(k, OBS_EXTRA[k]) for k in cfg.obs_extra]
    if terrain_obs:
        layout.append(("terrain", 2))
    if cfg.height_scan:
        layout.append(("height_scan", len(cfg.height_scan_x) * len(cfg.height_scan_y)))
    return layout


class LeggedGymOptions:
    """The preallocated parameters of the options a config turns on; Go2Env's hooks call it only when on."""

    def __init__(self, cfg: EnvConfig, n: int, control_dt: float, device, terrain_obs: bool):
        f32 = dict(dtype=torch.float32, device=device)
        self.cfg, self.n = cfg, n
        self.layout = obs_layout(cfg, terrain_obs)
        self.noise = noise_vector(cfg, self.layout, device)
        self.points = scan_points(cfg, device) if cfg.height_scan else None
        self.scan_dim = 0 if self.points is None else self.points.shape[0]
        self.obs_scales = {
            k: v
            for k, v in (
                ("command", cfg.command_obs_scale),
                ("base_lin_vel", cfg.lin_vel_obs_scale),
                ("base_ang_vel", cfg.ang_vel_obs_scale),
            )
            if v != 1.0
        }
        self.obs_active = bool(self.obs_scales) or self.points is not None
        self.contact_index = None  # None: Go2Env's own base-or-thigh rule (the default)
        if list(cfg.termination_contacts) != ["base", "thigh"] or cfg.termination_contact_force != 1.0:
            idx = [
                i
                for k in cfg.termination_contacts
                for i in range(SENSOR_GROUPS[k].start, SENSOR_GROUPS[k].stop)
            ]
            self.contact_index = torch.tensor(idx, dtype=torch.long, device=device)
        self.resample_steps = seconds_to_steps(cfg.command_resample_s, control_dt)
        self.push_steps = seconds_to_steps(cfg.push_interval_s, control_dt)
        self.step_counter = torch.zeros(
            (), dtype=torch.long, device=device
        )  # legged_gym's common_step_counter
        self.step_draws = self.noise is not None or self.resample_steps > 0 or self.push_steps > 0
        r = cfg.randomization
        self.per_joint_gains = r.kp_factor is not None or r.kd_factor is not None
        self.buckets = torch.zeros(r.robot_friction_buckets, **f32) if r.robot_friction is not None else None
        self.custom_draws = r.enabled and (
            self.per_joint_gains or self.buckets is not None or bool(r.at_creation)
        )

    def extra_rand_buffers(self, f32) -> dict[str, torch.Tensor]:
        """Per-world buffers of the extra randomised quantities (kept in Go2Env.rand)."""
        out = {}
        if self.per_joint_gains:
            out["kp_factor"] = torch.ones(self.n, robot.NUM_JOINTS, **f32)
            out["kd_factor"] = torch.ones(self.n, robot.NUM_JOINTS, **f32)
        if self.buckets is not None:
            out["robot_friction"] = torch.ones(self.n, **f32)
        return out

    # ----- hooks -----
    def observe(self, parts: list[torch.Tensor], st: dict, terrain) -> list[torch.Tensor]:
        """Observation parts with the obs scales applied and the height scan appended."""
        names = [name for name, _ in self.layout if name != "height_scan"]
        parts = [p * self.obs_scales[k] if k in self.obs_scales else p for k, p in zip(names, parts)]
        if self.points is not None:
            ground = terrain.height_at if terrain is not None else None
            parts.append(
                height_scan(
                    st["base_pos"],
                    st["base_quat"],
                    self.points,
                    ground,
                    self.cfg.height_scan_offset,
                    self.cfg.height_obs_scale,
                )
            )
        return parts

    def resample_commands(self, env) -> None:
        """legged_gym: new commands for the worlds whose episode step (after this one) is a multiple of N."""
        lo, hi = env.command_range
        new = torch.where(env._cmd_fixed, env._cmd_value, env._uniform(self.n, lo, hi))
        env.command.copy_(torch.where(due(env.episode_steps + 1, self.resample_steps), new, env.command))

    def push(self, env) -> None:
        """legged_gym: every N steps of the common counter, each world's base xy velocity is set at random."""
        self.step_counter += 1
        q = env.physics.qvel
        q.copy_(
            pushed_velocity(
                q, due(self.step_counter, self.push_steps).to(q.device), self.cfg.push_max_vel, env.rng
            )
        )

    def randomize(self, env, where) -> None:
        """Draw the randomised quantities (once at creation for those in ``at_creation``) and apply them."""
        r, rand, first = self.cfg.randomization, env.rand, env._first_reset
        if first and self.buckets is not None:  # the bucket values, drawn once as legged_gym does
            lo, hi = r.robot_friction
            self.buckets.copy_(env._uniform(self.buckets.shape, lo, hi))
        drawn = False
        for name, buf in rand.items():
            if name in r.at_creation and not first:
                continue
            if name == "robot_friction":
                new = bucketed(self.buckets, self.n, env.rng)
            elif name in ("kp_factor", "kd_factor"):
                lo, hi = getattr(r, name) or [1.0, 1.0]
                new = env._uniform(buf.shape, lo, hi)
            else:
                new = env._uniform(self.n, *getattr(r, name))
            buf.copy_(where(new, buf))
            drawn = True
        if drawn:
            env.physics.set_world_params_masked(env._reset_mask, *self.world_params(rand))

    def world_params(self, rand: dict) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """(base mass, gain factors, contact friction) of every world for the backend."""
        gains = (
            pd_gain_factors(rand["kp_factor"], rand["kd_factor"])
            if self.per_joint_gains
            else rand["pd_gain_factor"]
        )
        friction = rand["friction"]
        if self.buckets is not None:
            friction = combine_friction(
                friction, rand["robot_friction"], self.cfg.randomization.friction_combine
            )
        return robot.BASE_MASS + rand["added_base_mass"], gains, friction

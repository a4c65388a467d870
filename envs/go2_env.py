"""Go2Env: the paper's Go2 task as a batched TorchRL EnvBase; task code in torch, physics behind a backend."""

from __future__ import annotations

import dataclasses
import logging

import numpy as np
import torch
from torchrl.envs import EnvBase

from ampbench.envs import options
from ampbench.envs.terms import (
    TaskState,
    TermParams,
    compute_terms,
    soft_limits,
    tracking_lin_vel_x,
    update_air_time,
)
from ampbench.envs.backends.base import make_backend
from ampbench.core.cpu_aot import AotCaptureError, AotFunction
from ampbench.core.cuda_graph import TorchGraph
from ampbench.envs.config import BackendConfig, EnvConfig, TerrainConfig
from ampbench.envs.go2.model import (
    GROUND_FRICTION,
    SENSOR_CALF,
    SENSOR_FOOT,
    SENSOR_THIGH,
    SENSOR_TORQUE,
    LegKinematics,
    TorchKinematics,
)
from ampbench.envs.go2 import robot
from ampbench.envs.go2_setup import (
    action_scale_per_joint,
    build_scene,
    check_config,
    std_floor_ranges,
    warn_if_clips_unreachable,
)
from ampbench.envs.go2_observe import StateReadout
from ampbench.envs.go2_reset import ResetDraws
from ampbench.envs.go2_step import StepLoop
from ampbench.envs.surface_planes import SurfacePlanes
from ampbench.envs.terrain import level_distribution


# On the CPU inductor writes a cat as views into one buffer, each view made from Python on every call
# (~1 us apiece: 41 in the post-step, 26 in the reset, for the observation's and AMP features' parts);
# as masked loads in the fused kernel it costs no view (post-step 131 against 166 us a call at 16
# worlds, issue 30). Inductor leaves it off on the CPU, where masked loads can slow a kernel whose time
# is in its loops; here the kernel is 7 us of the call. The ahead-of-time packages (core/cpu_aot.py)
# gain too: a post-step call right after a physics step took 122-127 against 131-147 us (medians, 16 worlds).
INDUCTOR_OPTIONS = {"force_pointwise_cat": True}
log = logging.getLogger(__name__)


def _ahead_of_time(fn, args: tuple):
    """``fn`` as an AOTInductor package; through torch.compile where it cannot be captured whole
    (legged_gym options that draw inside the step from the env's generator)."""
    try:
        return AotFunction(fn, args, INDUCTOR_OPTIONS)
    except AotCaptureError as err:
        log.warning("%s; it runs through torch.compile instead", err)
        return torch.compile(fn, dynamic=False, options=INDUCTOR_OPTIONS)


# The readout (observations, terminations, specs), the reset and the step loop are mixins, each in its
# own module so that this one stays within the size rule: envs/go2_observe.py, go2_reset.py, go2_step.py.
class Go2Env(StateReadout, ResetDraws, StepLoop, EnvBase):
    """Unitree Go2 forward-velocity task (paper settings); see docs/architecture.md, "Env contract"."""

    def __init__(
        self,
        cfg: EnvConfig,
        terrain: TerrainConfig,
        backend: BackendConfig,
        num_envs: int,
        device="cpu",
        motion_lib=None,
        seed: int = 0,
    ):
        check_config(cfg, num_envs)
        options.check_options(cfg)
        device = torch.device(device)
        if device.type == "cuda" and device.index is None:
            device = torch.device("cuda", torch.cuda.current_device())
        self.cfg, self.terrain_cfg, self.motion_lib = cfg, terrain, motion_lib
        self.model, self.terrain = build_scene(terrain, backend, device)
        if backend.device == "auto" and device.type == "cuda":
            backend = dataclasses.replace(backend, device=str(device))  # physics on the env's GPU
        self.physics = make_backend(backend, self.model, num_envs, robot.DECIMATION)
        super().__init__(device=device, batch_size=torch.Size([num_envs]))
        self.n = num_envs
        self.control_dt = float(self.model.opt.timestep) * robot.DECIMATION
        if cfg.episode_length_s is not None:  # legged_gym: episode length in seconds
            cfg = self.cfg = dataclasses.replace(
                cfg, max_episode_steps=options.episode_steps(cfg, self.control_dt)
            )
        self.kin, self.legs = TorchKinematics(self.model, device), LegKinematics(self.model, device)
        self.surface_planes = (
            SurfacePlanes(self.model, self.terrain, self.legs, device) if self.model.nmocap else None
        )
        self.body_names = self.kin.body_names
        f32 = dict(dtype=torch.float32, device=device)
        self.default_pose = torch.tensor(robot.DEFAULT_POSE, **f32)
        self.action_scale = action_scale_per_joint(cfg, device)
        if motion_lib is not None:
            warn_if_clips_unreachable(motion_lib, self.default_pose, self.action_scale)
        lower, upper = (torch.tensor(x, **f32) for x in (robot.JOINT_LOWER, robot.JOINT_UPPER))
        self.action_joint_range = std_floor_ranges(self.action_scale)
        self.action_joint_type = torch.tensor(robot.JOINT_TYPE_INDEX, dtype=torch.long, device=device)
        self.command_range = self._command_range()
        if self.terrain is not None:  # the fastest command for a whole episode stays on its strip
            self.terrain.check_reach(self.command_range[1], cfg.max_episode_steps * self.control_dt)
        self.term_params = TermParams(
            cfg.tracking_sigma,
            self._height_target(),
            cfg.contact_force_limit,
            *soft_limits(lower, upper, cfg.soft_dof_pos_limit),
        )
        self.scales = dict(vars(cfg.rewards))
        if terrain.dof_pos_limits_scale is not None:
            self.scales["dof_pos_limits"] = terrain.dof_pos_limits_scale
        self.rng = torch.Generator(device=device)  # one object for good: CUDA graphs register it
        self.opts = options.LeggedGymOptions(cfg, num_envs, self.control_dt, device, self._terrain_obs)
        self._alloc_buffers(f32)
        self.rand.update(self.opts.extra_rand_buffers(f32))
        # amplitude as a share of the top level's (max_height / 2: the surface spans 0 to 2 A)
        self._terrain_obs_scale = torch.tensor([1.0 / max(0.5 * terrain.max_height, 1e-6), 1.0], **f32)
        self._make_specs()
        self._step_graph = self._reset_graph = None
        self._post_step_fn, self._reset_writes_fn = self._post_step, self._reset_writes
        self._set_targets_fn, self._tail_fn = self._set_targets, None
        self._place_fn = self.surface_planes.place if self.surface_planes is not None else None
        if device.type == "cuda" and self.physics.device == device and backend.cuda_graph:
            self._make_graphs()
        if backend.compile:
            self._compile_task_code()
        self._set_seed(seed)

    def _compile_task_code(self) -> None:
        """Compile the step's task code (joint targets, post-step), the reset's writes and start states,
        the plane placement.

        Eager, each of a step's ~150 small torch ops costs a few microseconds of dispatch: at 16-64 CPU
        worlds the task code costs as much as the physics (issue 30). Inductor fuses them into a few
        C++ loops, run ahead of time compiled (core/cpu_aot.py); the reset's draws and per-world
        model fields stay eager. step_and_maybe_reset runs the post-step and the masked reset as one
        package (go2_step._step_tail); the two apart serve TorchRL's step and reset.
        """
        if self.device.type != "cpu":
            raise ValueError(f"backend.compile is for the CPU (CUDA replays graphs), got {self.device}")
        self._set_targets_fn = _ahead_of_time(self._set_targets, (self._action.clone(),))
        self._post_step_fn = _ahead_of_time(self._post_step, ())
        self._reset_writes_fn = _ahead_of_time(self._reset_writes, self._reset_example_args())
        if self._place_fn is not None:
            p = self.physics
            self._place_fn = _ahead_of_time(self._place_fn, (p.qpos, p.mocap_pos, p.mocap_quat))
        if self.physics.device.type == "cpu":
            self._tail_fn = self._tail_package()

    def _tail_package(self) -> AotFunction | None:
        """go2_step._step_tail as a package; None where it can't be captured whole (legged_gym's
        options drawing in the step) or has state of its own: the step then runs it in parts."""
        if hasattr(self.terrain, "update_curriculum"):
            # terrain=author's curriculum keeps Python state (its streak buffers, made at first use),
            # which a package would not see change: its reset runs eagerly, around the reset's writes
            return None
        first, self._first_reset = self._first_reset, False  # the tail runs after the first reset only
        try:
            return AotFunction(self._step_tail, self._reset_example_args(), INDUCTOR_OPTIONS)
        except AotCaptureError as err:
            log.info("%s; the step runs the post-step and the reset apart", err)
            return None
        finally:
            self._first_reset = first

    def _reset_example_args(self) -> tuple:
        """Arguments of the reset's writes to capture them with: draws in [0, 1), made apart from
        ``self.rng`` and the global generator (both keep their streams)."""
        return (torch.rand(self._draw_total(), generator=torch.Generator().manual_seed(0)),)

    def _make_graphs(self, eager: bool = False) -> None:
        """Step and reset task code as CUDA graphs (``eager``: the plumbing without capture, for tests)."""
        bufs = [
            self.last_action,
            self.last_joint_vel,
            self.episode_steps,
            self.tracking_sum,
            self.episode_return,
            self._bad_worlds,
            self.feet_air,
            self.last_foot_contact,
        ]
        extra, gens = (
            ([self.command, self.physics.qvel, self.opts.step_counter], [self.rng])
            if self.opts.step_draws
            else ([], [])
        )  # options drawing in the step (envs/options.py)
        self._step_graph = TorchGraph(self._post_step, bufs + extra, generators=gens, eager=eager)
        state = [
            self.physics.qpos,
            self.physics.qvel,
            *self.physics.param_tensors(),
            self.command,
            self.levels,
            *bufs[:5],
            *bufs[6:],
            *self.rand.values(),
        ]
        self._reset_graph = TorchGraph(self._reset_masked, state, generators=[self.rng], eager=eager)

    # ----- setup -----
    def _command_range(self) -> tuple[float, float]:
        if self.motion_lib is not None and self.cfg.command_from_clips:
            speeds = torch.as_tensor(self.motion_lib.clip_speeds, dtype=torch.float32)
            lo, hi = (
                float(speeds.min()) - self.cfg.command_margin,
                float(speeds.max()) + self.cfg.command_margin,
            )
            return max(lo, 0.0), hi
        lo, hi = self.cfg.command_range
        if not lo <= hi:
            raise ValueError(
                f"env.command_range must be [low, high] with low <= high, got {self.cfg.command_range}"
            )
        return float(lo), float(hi)

    def _height_target(self) -> float:
        if self.cfg.base_height_target is not None:
            return float(self.cfg.base_height_target)
        if self.motion_lib is not None:
            return float(self.motion_lib.mean_base_height)
        return self._standing_height()

    def _standing_height(self) -> float:
        """Base height at which the default pose's lowest foot touches flat ground."""
        feet = self.legs.feet(self.default_pose[None])
        return float(-feet[0, :, 2].min()) + robot.FOOT_RADIUS

    def _alloc_buffers(self, f32) -> None:
        n, j = self.n, robot.NUM_JOINTS
        self.command = torch.zeros(n, **f32)
        self.last_action = torch.zeros(n, j, **f32)
        self.last_joint_vel = torch.zeros(n, j, **f32)
        self.episode_steps = torch.zeros(n, dtype=torch.long, device=self.device)
        self.tracking_sum = torch.zeros(n, **f32)
        self.episode_return = torch.zeros(n, **f32)
        self.feet_air = torch.zeros(n, 4, **f32)  # feet_air_time's per-foot state (terms.update_air_time)
        self.last_foot_contact = torch.zeros(n, 4, dtype=torch.bool, device=self.device)
        self._bad_worlds = torch.zeros((), dtype=torch.long, device=self.device)
        self.rand = {
            "added_base_mass": torch.zeros(n, **f32),
            "pd_gain_factor": torch.ones(n, **f32),
            "friction": torch.full((n,), GROUND_FRICTION, **f32),
        }
        self.levels = torch.zeros(n, dtype=torch.long, device=self.device)
        self.columns = torch.zeros(n, dtype=torch.long, device=self.device)
        self._action = torch.zeros(n, j, **f32)
        self._reset_mask = torch.ones(n, dtype=torch.bool, device=self.device)
        self._reset_flags = self._reset_mask.numpy() if self.device.type == "cpu" else None  # a view
        self._cmd_fixed = torch.zeros((), dtype=torch.bool, device=self.device)
        self._cmd_value = torch.zeros((), **f32)
        if self.device.type == "cuda":
            self._finite_host = torch.ones((), dtype=torch.bool).pin_memory()
            self._finite_event = torch.cuda.Event()
        self._first_reset = True
        self._draw_count = None  # numbers one reset draws (go2_reset._draw_total)
        self._cell_pinned = torch.zeros((), dtype=torch.bool, device=self.device)  # set_terrain_cell
        self._cell = torch.zeros(2, dtype=torch.long, device=self.device)

    def _set_seed(self, seed):
        self.rng.manual_seed(int(seed or 0))

    def _uniform(self, shape: int | tuple[int, ...], lo: float, hi: float) -> torch.Tensor:
        return lo + (hi - lo) * torch.rand(shape, generator=self.rng, device=self.device)

    # ----- public extras -----
    def set_command(self, vx: float | None) -> None:
        """Fix the forward-velocity command of every world (None: back to per-episode sampling)."""
        if vx is not None and not np.isfinite(vx):
            raise ValueError(f"command must be finite, got {vx}")
        self._cmd_fixed.fill_(vx is not None)
        self._cmd_value.fill_(0.0 if vx is None else float(vx))
        if vx is not None:
            self.command.fill_(float(vx))

    @property
    def bad_world_count(self) -> int:
        """Worlds reset because their state became NaN or exploded, since construction."""
        return int(self._bad_worlds)

    def level_distribution(self) -> torch.Tensor:
        """Share of worlds on each terrain level ([1] on flat ground)."""
        return level_distribution(self.levels, self.terrain.levels if self.terrain is not None else 1)

    def set_terrain_cell(self, level: int, column: int) -> None:
        """Pin every later episode to wave strip (level, column), curriculum off (`ampbench eval`)."""
        if self.terrain is None or not (
            0 <= level < self.terrain.levels and 0 <= column < self.terrain.columns
        ):
            raise ValueError(f"terrain cell ({level}, {column}) is not on this terrain")
        self._cell.copy_(torch.tensor([level, column]))  # in place: a captured reset graph reads them
        self._cell_pinned.fill_(True)

    # ----- step (the rest is envs/go2_step.py) -----
    def _post_step(self) -> dict:
        """Task code after the physics: rewards, terminations, observations; in-place buffer updates only."""
        qpos, qvel = self.physics.qpos, self.physics.qvel
        bad = (
            ~(torch.isfinite(qpos).all(-1) & torch.isfinite(qvel).all(-1))
            | (qvel.abs().amax(-1) > self.cfg.explode_velocity)
            | self.physics.diverged
        )
        bad = bad.to(self.device)
        # Exploded worlds: zero their readout (no host sync), terminate them, count them on the device.
        self._bad_worlds += bad.sum()
        st = self._read_state(bad)
        tracking, terms, reward = self._step_rewards(st)
        self.last_action.copy_(self._action)
        self.last_joint_vel.copy_(st["joint_vel"])
        self.episode_steps += 1
        if self.opts.push_steps:
            self.opts.push(self)
        self.tracking_sum += tracking
        terminated = self._terminated(st, st["sensor"]) | bad
        truncated = (self.episode_steps >= self.cfg.max_episode_steps) & ~terminated
        obs, amp = self._observe(st)
        reward = torch.where(bad, torch.zeros_like(reward), reward)
        self.episode_return += reward
        return {
            "observation": obs,
            "amp_obs": amp,
            "reward": reward[:, None],
            **self._episode_stats(),
            "done": (terminated | truncated)[:, None],
            "terminated": terminated[:, None],
            "truncated": truncated[:, None],
            "tracking_ratio": tracking,
            "reward_terms": terms,
        }

    def _step_rewards(self, st: dict) -> tuple[torch.Tensor, dict, torch.Tensor]:
        """(tracking score, weighted reward terms, their sum) of the step; part of :meth:`_post_step`.

        Kept apart only for length: it runs at the same point of the step, in the same order (the
        task state reads ``last_joint_vel`` before _post_step updates it; a command resample changes
        ``self.command`` in place before the terms read it).
        """
        sensor = st["sensor"]
        task = TaskState(
            command=self.command,
            base_lin_vel=st["base_lin_vel"],
            base_ang_vel=st["base_ang_vel"],
            base_height=st["base_height"],
            joint_pos=st["joint_pos"],
            joint_acc=(st["joint_vel"] - self.last_joint_vel) / self.control_dt,
            torques=sensor[:, SENSOR_TORQUE],
            foot_force=sensor[:, SENSOR_FOOT],
            collision_force=torch.cat((sensor[:, SENSOR_THIGH], sensor[:, SENSOR_CALF]), -1),
        )
        if self.opts.resample_steps:
            self.opts.resample_commands(self)
        if self.scales["feet_air_time"] != 0:
            task.foot_air_time, task.foot_first_contact, air, contact = update_air_time(
                self.feet_air, self.last_foot_contact, task.foot_force, self.control_dt
            )
            self.feet_air.copy_(air)
            self.last_foot_contact.copy_(contact)
        tracking = tracking_lin_vel_x(task, self.term_params)
        terms = compute_terms(
            task, self.term_params, self.scales, self.control_dt, known={"tracking_lin_vel_x": tracking}
        )
        reward = (
            torch.stack(list(terms.values()), 0).sum(0) if terms else torch.zeros(self.n, device=self.device)
        )
        if self.cfg.only_positive_rewards:
            reward = options.only_positive(reward)
        return tracking, terms, reward

    def _episode_stats(self) -> dict[str, torch.Tensor]:
        """Return and length of each world's episode so far (copies: the buffers change in place)."""
        return {
            "episode_reward": self.episode_return[:, None].clone(),
            "step_count": self.episode_steps[:, None].clone(),
        }

"""Go2Env's reset: the masked reset, its draws (curriculum, random numbers, start states), randomisation.

A mixin of Go2Env (envs/go2_env.py), kept apart to hold that file to one subject; every method
reads and writes the env's own buffers in place, as the masked (graph) reset needs.
"""

from __future__ import annotations

import math

import torch
from tensordict import TensorDict

from ampbench.envs import rotations
from ampbench.envs.config import STANDARD_RANDOMIZED
from ampbench.envs.go2 import robot
from ampbench.envs.terrain import update_levels


class ResetDraws:
    """Go2Env's masked reset (:meth:`_reset_masked`) and its per-world draws."""

    @property
    def _resets_from_motion(self) -> bool:
        """Whether resets start from the motion library's states (reference-state initialisation)."""
        return self.motion_lib is not None and self.cfg.reset_from_motion

    def _update_curriculum(self, where) -> None:
        """Move worlds between levels by their episode's tracking score; the first reset places them."""
        t, n = self.terrain, self.n
        if hasattr(t, "update_curriculum"):  # terrain=author: its own rule (envs/terrain_author.py)
            t.update_curriculum(self, where)
        elif self._first_reset:
            if self.terrain_cfg.curriculum:
                self.levels.zero_()
            else:
                self.levels.copy_(torch.randint(0, t.levels, (n,), generator=self.rng, device=self.device))
            self.columns.copy_(torch.randint(0, t.columns, (n,), generator=self.rng, device=self.device))
        elif self.terrain_cfg.curriculum:
            score = self.tracking_sum / self.cfg.max_episode_steps
            new = update_levels(
                self.levels,
                score,
                self.terrain_cfg.promote_threshold,
                self.terrain_cfg.demote_threshold,
                t.levels,
            )
            self.levels.copy_(where(new, self.levels))
        # the evaluation pin (set_terrain_cell), for the new episodes only: a world that goes on stays
        self.levels.copy_(where(torch.where(self._cell_pinned, self._cell[0], self.levels), self.levels))
        self.columns.copy_(where(torch.where(self._cell_pinned, self._cell[1], self.columns), self.columns))

    def _draw_layout(self) -> list[tuple[str, tuple[int, ...], float, float]]:
        """(name, shape, low, high) of every uniform a reset draws from ``self.rng``, in draw order."""
        n, layout = self.n, []
        if self._resets_from_motion:  # the motion library's (clip, phase) uniforms of the start states
            layout += [("clip", (n,), 0.0, 1.0), ("phase", (n,), 0.0, 1.0)]
        else:
            layout.append(("noise", (n, 12), -1.0, 1.0))
        if self.terrain is not None:
            layout.append(("jitter", (n, 2), -1.0, 1.0))
        r = self.cfg.randomization
        if r.enabled:
            layout += [(name, (n,), *getattr(r, name)) for name in STANDARD_RANDOMIZED]
        return layout + [("command", (n,), *self.command_range)]

    def _draw_total(self) -> int:
        """How many numbers one reset draws from ``self.rng`` (the layout's sizes; counted once)."""
        if self._draw_count is None:
            self._draw_count = sum(math.prod(shape) for _, shape, _, _ in self._draw_layout())
        return self._draw_count

    def _reset_draws(self) -> torch.Tensor:
        """Every uniform in [0, 1) a reset draws from ``self.rng``, for all worlds, flat in layout order.

        One draw of their total count (~5 us, where a draw each cost ~60 at 16 CPU worlds: issue 30);
        on the CPU its numbers are those the separate draws would give (tests/envs/test_go2_step.py).
        A CPU step that resets no world makes it too, so that the stream is the masked reset's.
        """
        return torch.rand(self._draw_total(), generator=self.rng, device=self.device)

    def _split_draws(self, flat: torch.Tensor) -> dict[str, torch.Tensor]:
        """:meth:`_reset_draws`' numbers as the layout's draws, each scaled to its (low, high).

        No draws of its own: it runs inside the reset's compiled writes.
        """
        out, at = {}, 0
        for name, shape, lo, hi in self._draw_layout():
            size = math.prod(shape)
            out[name] = lo + (hi - lo) * flat[at : at + size].view(shape)
            at += size
        return out

    def _start_states(self, draws: dict[str, torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
        """Candidate (qpos, qvel) of every world: reference-state initialisation from the motion
        library at the draws' (clip, phase) uniforms, else the default pose with noise; placed on its
        terrain cell."""
        n = self.n
        if self._resets_from_motion:
            qpos, qvel = self._qpos_qvel(self.motion_lib.reset_states_at(draws["clip"], draws["phase"]))
        else:
            qpos = torch.zeros(n, self.model.nq, device=self.device)
            qvel = torch.zeros(n, self.model.nv, device=self.device)
            qpos[:, 2] = self.term_params.base_height_target + 0.01
            qpos[:, 3] = 1.0
            qpos[:, 7:] = self.default_pose + draws["noise"] * self.cfg.reset_noise
        if self.terrain is not None:
            xy = self.terrain.origin(self.levels, self.columns)
            j = self.terrain_cfg.spawn_jitter
            xy = xy + draws["jitter"] * j
            qpos[:, :2] = xy
            qpos[:, 2] += self.terrain.height_at(xy) + 0.01
        return qpos, qvel

    def _qpos_qvel(self, s) -> tuple[torch.Tensor, torch.Tensor]:
        """MuJoCo's (qpos [k, nq], qvel [k, nv]) of motion states ``s`` (world-frame base velocity)."""
        k = s.joint_pos.shape[0]
        qpos = torch.zeros(k, self.model.nq, device=self.device)
        qvel = torch.zeros(k, self.model.nv, device=self.device)
        quat = rotations.quat_normalize(s.root_quat.to(self.device, torch.float32))
        qpos[:, 2], qpos[:, 3:7] = s.root_pos[:, 2].to(self.device), quat
        qpos[:, 7:], qvel[:, 6:] = s.joint_pos.to(self.device), s.joint_vel.to(self.device)
        qvel[:, :3] = rotations.quat_rotate(quat, s.base_lin_vel.to(self.device, torch.float32))
        qvel[:, 3:6] = s.base_ang_vel.to(self.device)
        return qpos, qvel

    def _randomize(self) -> None:
        """The new episodes' model fields: base mass, PD gains, ground friction (``self.rand``).

        Eager, after the compiled writes: the standard draws' buffers are set there
        (:meth:`_reset_writes`); legged_gym's options draw their own here (envs/options.py).
        """
        if self.opts.custom_draws:  # per-joint gains, robot friction, draws at creation
            return self.opts.randomize(self, self._where_reset)
        if not self.cfg.randomization.enabled:
            return  # nominal model values stay in place
        if self.physics.stages_params:  # staged by the reset's writes
            return self.physics.apply_staged_params(self._reset_mask)
        self.physics.set_world_params_masked(self._reset_mask, *self._world_params())

    def _world_params(self) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Every world's (base mass, PD gain factor, ground friction) from its standard draws."""
        return (
            robot.BASE_MASS + self.rand["added_base_mass"],
            self.rand["pd_gain_factor"],
            self.rand["friction"],
        )

    def _reset(self, tensordict: TensorDict | None = None, **kwargs) -> TensorDict:
        mask = None if tensordict is None else tensordict.get("_reset", None)
        if mask is None or self._first_reset:
            self._reset_mask.fill_(True)
        else:
            self._reset_mask.copy_(mask.reshape(self.n))
        out = {k: v.clone() for k, v in self._replay_reset().items()}  # replay outputs are reused
        self._first_reset = False
        zeros = torch.zeros(self.n, device=self.device)
        terms = {k: zeros.clone() for k in self.observation_spec["reward_terms"].keys()}
        return TensorDict(
            {**out, "tracking_ratio": zeros.clone(), "reward_terms": TensorDict(terms, batch_size=[self.n])},
            batch_size=[self.n],
            device=self.device,
        )

    def _replay_reset(self) -> dict:
        """:meth:`_reset_masked`, as a CUDA-graph replay once the first reset has run (outputs are reused)."""
        if self._reset_graph is None or self._first_reset:
            return self._reset_masked()
        return self._reset_graph()

    def _reset_masked(self) -> dict:
        """Reset the worlds flagged in ``_reset_mask``: candidates for every world, kept where flagged.

        Fixed shapes and no host syncs, so that on CUDA the whole reset replays as one graph.
        """
        if self.terrain is not None:
            self._update_curriculum(self._where_reset)
        out = self._reset_writes_fn(self._reset_draws())
        self._reset_host_work()
        return out

    def _reset_host_work(self) -> None:
        """A masked reset's work after its writes: the solver warm-start and the per-world model
        fields of the flagged worlds (not read by the readout)."""
        self.physics.reset_warmstart_masked(self._reset_mask)  # a backend keeping warm starts moves it
        self._randomize()

    def _where_reset(self, new: torch.Tensor, old: torch.Tensor) -> torch.Tensor:
        """``new`` in the worlds flagged in ``_reset_mask``, ``old`` elsewhere (``old``'s dtype)."""
        m = self._reset_mask.view(-1, *[1] * (old.dim() - 1))
        return torch.where(m.to(old.device), new.to(old.device, old.dtype), old)

    def _reset_writes(self, flat_draws: torch.Tensor) -> dict:
        """The reset's tensor work from its draws: start states, their writes (with the command, the
        randomised quantities and cleared buffers), and the readout.

        No draws and no host reads: backend.compile compiles it whole (one graph per env size).
        """
        where, m = self._where_reset, self._reset_mask
        draws = self._split_draws(flat_draws)
        qpos, qvel = self._start_states(draws)
        command = draws["command"]
        self.physics.qpos.copy_(where(qpos, self.physics.qpos))
        self.physics.qvel.copy_(where(qvel, self.physics.qvel))
        cmd = torch.where(self._cmd_fixed, self._cmd_value, command)
        self.command.copy_(where(cmd, self.command))
        if self.cfg.randomization.enabled and not self.opts.custom_draws:
            for name in STANDARD_RANDOMIZED:
                self.rand[name].copy_(where(draws[name], self.rand[name]))
            if self.physics.stages_params:  # the model fields' values, applied by _randomize
                self.physics.stage_world_params(*self._world_params())
        self.last_joint_vel.copy_(where(qvel[:, 6:], self.last_joint_vel))
        for buf in (
            self.last_action,
            self.episode_steps,
            self.tracking_sum,
            self.episode_return,
            self.feet_air,
            self.last_foot_contact,
        ):  # in place, one op each (capture-safe: fixed shapes, no sync)
            buf.masked_fill_(m.view(-1, *[1] * (buf.dim() - 1)), 0)
        obs, amp = self._readout()
        return {"observation": obs, "amp_obs": amp, **self._episode_stats()}

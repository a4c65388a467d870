"""Go2Env's reset: the masked reset, its draws (curriculum, random numbers, start states), randomisation.

A mixin of Go2Env (envs/go2_env.py), kept apart to hold that file to one subject; every method
reads and writes the env's own buffers in place, as the masked (graph) reset needs.
"""

from __future__ import annotations

import math

import torch
from tensordict import TensorDict

from ampbench.envs import rotations
from ampbench.envs.go2 import robot
from ampbench.envs.terrain import update_levels


class ResetDraws:
    """Go2Env's masked reset (:meth:`_reset_masked`) and its per-world draws."""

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
        self.levels.copy_(torch.where(self._cell_pinned, self._cell[0], self.levels))  # evaluation pin
        self.columns.copy_(torch.where(self._cell_pinned, self._cell[1], self.columns))

    def _draw_layout(self) -> list[tuple[str, tuple[int, ...], float, float]]:
        """(name, shape, low, high) of every uniform a reset draws from ``self.rng``, in draw order."""
        n, layout = self.n, []
        if self.motion_lib is None or not self.cfg.reset_from_motion:
            layout.append(("noise", (n, 12), -1.0, 1.0))
        if self.terrain is not None:
            layout.append(("jitter", (n, 2), -1.0, 1.0))
        r = self.cfg.randomization
        if r.enabled:
            layout += [
                (name, (n,), *getattr(r, name)) for name in ("added_base_mass", "pd_gain_factor", "friction")
            ]
        return layout + [("command", (n,), *self.command_range)]

    def _reset_draws(self) -> dict[str, torch.Tensor]:
        """Every number a reset draws from ``self.rng``, for all worlds, in one fixed order.

        Kept apart from their use so that a CPU step that resets no world can make the same draws
        and skip the rest (the motion library's reset states draw from torch's global generator,
        and only when a world resets).
        """
        return {name: self._uniform(shape, lo, hi) for name, shape, lo, hi in self._draw_layout()}

    def _skip_reset_draws(self) -> None:
        """Advance ``self.rng`` past :meth:`_reset_draws` in one call (CPU: the same stream).

        The CPU generator hands out consecutive numbers, so one draw of their total count leaves it
        where the separate draws would (tests/envs/test_go2_step.py checks it); ~5 us, not ~60.
        """
        if self._draw_count is None:
            self._draw_count = sum(math.prod(shape) for _, shape, _, _ in self._draw_layout())
        torch.rand(self._draw_count, generator=self.rng, device=self.device)

    def _state_uniforms(self) -> tuple[torch.Tensor, torch.Tensor] | None:
        """The motion library's (clip, phase) uniforms [N] of the reset states (None: noise resets).

        A graph needs fixed shapes and no host reads: there every world draws its pair. On the CPU
        only the flagged worlds do, often a few of many, and the others' entries are zeros (their
        candidate states are masked out): the global generator's stream is the flagged worlds' own.
        """
        if self.motion_lib is None or not self.cfg.reset_from_motion:
            return None
        if self._reset_graph is not None or self.device.type != "cpu":
            return self.motion_lib.reset_uniforms(self.n)
        rows = self._reset_mask.nonzero().squeeze(-1)
        full = torch.zeros(2, self.n, device=self.device)
        if rows.numel():
            full[:, rows] = torch.stack(self.motion_lib.reset_uniforms(int(rows.numel())))
        return full[0], full[1]

    def _start_states(
        self, draws: dict[str, torch.Tensor], u: tuple[torch.Tensor, torch.Tensor] | None
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Candidate (qpos, qvel) of every world: reference-state initialisation from the motion
        library's uniforms ``u``, else the default pose with noise; placed on its terrain cell."""
        n = self.n
        if u is not None:
            qpos, qvel = self._qpos_qvel(self.motion_lib.reset_states_at(*u))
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

    def _randomize(self, where, draws: dict[str, torch.Tensor]) -> None:
        """Per-world base mass, PD gain factor and ground friction for the new episodes."""
        if self.opts.custom_draws:  # per-joint gains, robot friction, draws at creation (envs/options.py)
            return self.opts.randomize(self, where)
        if not self.cfg.randomization.enabled:
            return  # nominal model values stay in place
        for name in ("added_base_mass", "pd_gain_factor", "friction"):
            self.rand[name].copy_(where(draws[name], self.rand[name]))
        self.physics.set_world_params_masked(
            self._reset_mask,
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
        draws = self._reset_draws()
        out = self._reset_writes_fn(draws, self._state_uniforms())
        self.physics.reset_warmstart_masked(self._reset_mask.to(self.physics.device))
        self._randomize(self._where_reset, draws)  # model fields: not read by the readout
        return out

    def _where_reset(self, new: torch.Tensor, old: torch.Tensor) -> torch.Tensor:
        """``new`` in the worlds flagged in ``_reset_mask``, ``old`` elsewhere (``old``'s dtype)."""
        m = self._reset_mask.view(-1, *[1] * (old.dim() - 1))
        return torch.where(m.to(old.device), new.to(old.device, old.dtype), old)

    def _reset_writes(
        self, draws: dict[str, torch.Tensor], u: tuple[torch.Tensor, torch.Tensor] | None
    ) -> dict:
        """The reset's tensor work from its draws: start states, their writes (with the command and
        cleared buffers), and the readout.

        No draws and no host reads: backend.compile compiles it whole (one graph per env size).
        """
        where, m = self._where_reset, self._reset_mask
        qpos, qvel = self._start_states(draws, u)
        command = draws["command"]
        self.physics.qpos.copy_(where(qpos, self.physics.qpos))
        self.physics.qvel.copy_(where(qvel, self.physics.qvel))
        cmd = torch.where(self._cmd_fixed, self._cmd_value, command)
        self.command.copy_(where(cmd, self.command))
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

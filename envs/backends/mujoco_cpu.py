"""MuJoCo C backend: worlds stepped by ``mujoco.rollout`` on a persistent thread pool (CPU, float64)."""

from __future__ import annotations

import copy
import ctypes
import glob
import os

import mujoco
import numpy as np
import torch
from mujoco import rollout

from ampbench.envs.backends.base import PhysicsBackend, pd_base, pd_params
from ampbench.envs.go2.model import ground_geom_ids

_STATE = mujoco.mjtState.mjSTATE_FULLPHYSICS
# What each sub-step's control row sets: the servo targets, then the mocap poses (surface planes), in
# mj_setState's order. Mocap poses are not part of the full-physics state, so they ride with ctrl.
_CONTROL = (
    mujoco.mjtState.mjSTATE_CTRL | mujoco.mjtState.mjSTATE_MOCAP_POS | mujoco.mjtState.mjSTATE_MOCAP_QUAT
)


def _state_slices(model: mujoco.MjModel) -> tuple[slice, slice]:
    """Where qpos and qvel sit inside a full-physics state vector (time first, then qpos, qvel)."""
    t = mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_TIME)
    return slice(t, t + model.nq), slice(t + model.nq, t + model.nq + model.nv)


def clear_profiling_timer() -> bool:
    """Clear MuJoCo's profiling timer (the C global ``mjcb_time``) for this process; whether it was cleared.

    mujoco 4's Python bindings install a steady-clock timer on import, which ``mj_step`` calls at the
    start and end of every pipeline stage only to fill ``MjData.timer``: ~4.5 % of a single-thread Go2
    ``mj_step`` on this project's CPU (perf: ``clock_gettime`` and the bindings' callback; issue 30).
    Nothing here reads ``MjData.timer``.
    ``mujoco.set_mjcb_time(None)`` restores that default rather than clearing it, so the documented C
    global is set to NULL itself; the physics is the same to the bit (tests/envs/test_backends.py).
    """
    libs = glob.glob(os.path.join(os.path.dirname(mujoco.__file__), "*mujoco*.so*")) + glob.glob(
        os.path.join(os.path.dirname(mujoco.__file__), "*mujoco*.dylib")
    )
    for path in libs:
        try:
            ctypes.c_void_p.in_dll(ctypes.CDLL(path), "mjcb_time").value = None
            return True
        except (OSError, ValueError):  # not MuJoCo's engine library, or no such symbol: the timer stays
            continue
    return False


def _host(x) -> np.ndarray:
    """A numpy array of ``x`` (a tensor on any device, an array or a list)."""
    return x.cpu().numpy() if isinstance(x, torch.Tensor) else np.asarray(x)


class MujocoBackend(PhysicsBackend):
    """``mujoco.rollout`` over N full-physics states; one MjModel copy per world once params differ.

    ``mujoco.rollout`` is the multi-threaded batch API of mujoco 4.0 (there is no ``mujoco.batch``
    module in this release). It keeps no warm-start between calls, so each control step starts the
    solver cold; the Newton solver converges in a few iterations on this model, so this costs little.
    """

    name = "mujoco"
    stages_params = True

    def __init__(self, model: mujoco.MjModel, num_envs: int, nsub: int, threads: int = 0):
        model = copy.copy(model)  # its own copy: the flag below is this backend's, not the caller's
        # The Go2 is one kinematic tree, so its constraints form one island at most: MuJoCo's island
        # discovery (on by default since 3.3.6) is pure cost here, ~7 % of a step on this project's CPU,
        # and the solution is the same to the bit (tests/envs/test_backends.py). MuJoCo Warp keeps the
        # model's flags (the GPU path as it was).
        model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_ISLAND)
        super().__init__(model, num_envs, nsub)
        clear_profiling_timer()
        self._pd_base_t = pd_base(model, torch.float64, "cpu")  # made once
        self._pd_base = tuple(x.numpy() for x in self._pd_base_t)
        if threads < 0:
            raise ValueError(f"backend.threads must be >= 0, got {threads}")
        self.nthread = threads or (os.cpu_count() or 1)
        data = mujoco.MjData(model)
        if model.nkey:
            mujoco.mj_resetDataKeyframe(model, data, 0)
        nstate = mujoco.mj_stateSize(model, _STATE)
        init = np.empty(nstate)
        mujoco.mj_getState(model, data, init, _STATE)
        self._state = np.tile(init, (num_envs, 1))
        self._out_state = np.empty((num_envs, nsub, nstate))
        self._out_sensor = np.empty((num_envs, nsub, model.nsensordata))
        control = np.empty(mujoco.mj_stateSize(model, _CONTROL))
        mujoco.mj_getState(model, data, control, _CONTROL)
        self._ctrl = np.tile(control, (num_envs, 1))
        self._ctrl_seq = np.empty((num_envs, nsub, control.size))
        self._shared = [model] * num_envs
        self._sensor = np.zeros((num_envs, model.nsensordata))
        self._models: list[mujoco.MjModel] | None = None
        self._datas = [mujoco.MjData(model) for _ in range(self.nthread)]
        self._pool = rollout.Rollout(nthread=self.nthread)
        # Two chunks per thread, not rollout's default of ten (one world per chunk below 20 worlds):
        # each chunk costs ~30 us of set-up, a tenth of the physics at 16 worlds; the Go2's worlds
        # cost about the same, so two per thread keep the threads as evenly loaded (bench env).
        self._chunk = max(1, -(-num_envs // (2 * self.nthread)))
        qs, vs = _state_slices(model)
        st = torch.from_numpy(self._state)
        self.qpos, self.qvel = st[:, qs], st[:, vs]
        nu, nm = model.nu, model.nmocap
        row = torch.from_numpy(self._ctrl)
        self.ctrl = row[:, :nu]
        self.mocap_pos = row[:, nu : nu + 3 * nm].unflatten(1, (nm, 3))
        self.mocap_quat = row[:, nu + 3 * nm :].unflatten(1, (nm, 4))
        self.sensordata = torch.from_numpy(self._sensor)
        self._ground = ground_geom_ids(model)
        self._diverged = torch.zeros(num_envs, dtype=torch.bool)
        kp, bias = self._pd_base_t  # stage_world_params' rows, the nominal values until a reset stages
        self._staged = (
            torch.full((num_envs,), float(model.body_mass[1]), dtype=torch.float64),
            kp.repeat(num_envs, 1),
            bias.repeat(num_envs, 1, 1),
            torch.full((num_envs,), float(model.geom_friction[self._ground[0], 0]), dtype=torch.float64),
        )
        self._staged_mass, self._staged_kp, self._staged_bias, self._staged_friction = self._staged
        self._staged_rows = tuple(x.numpy() for x in self._staged)  # views, made once

    @property
    def diverged(self) -> torch.Tensor:
        return self._diverged

    @property
    def device(self) -> torch.device:
        return torch.device("cpu")

    @property
    def device_name(self) -> str:
        return f"cpu (MuJoCo C, {self.nthread} threads)"

    def step(self) -> None:
        models = self._models if self._models is not None else self._shared
        self._ctrl_seq[:] = self._ctrl[:, None, :]
        # Every buffer is preallocated with exact shapes: skip the wrapper's per-call checks and tiling.
        self._pool.rollout(
            models,
            self._datas,
            self._state,
            self._ctrl_seq,
            nstep=self.nsub,
            control_spec=int(_CONTROL),
            state=self._out_state,
            sensordata=self._out_sensor,
            skip_checks=True,
            chunk_size=self._chunk,
        )
        # MuJoCo C resets a diverging world (mj_checkPos/Vel/Acc) to qpos0 and time 0: spot it by its clock.
        t0 = self._state[:, 0].copy()
        self._state[:] = self._out_state[:, -1]
        self._diverged[:] = torch.from_numpy(
            self._state[:, 0] < t0 + 0.5 * self.nsub * self.model.opt.timestep
        )
        self._sensor[:] = self._out_sensor[:, -1]

    def world_data(self, i: int) -> tuple[mujoco.MjModel, mujoco.MjData]:
        """World ``i``'s model and a fresh MjData at its current state (for single-thread baselines)."""
        model = self._models[i] if self._models is not None else self.model
        data = mujoco.MjData(model)
        mujoco.mj_setState(model, data, self._state[i], _STATE)
        mujoco.mj_setState(model, data, self._ctrl[i], _CONTROL)
        return model, data

    def set_world_params(self, ids, base_mass, gain_factor, friction) -> None:
        # numpy on a reset's few rows: ~30 us less than torch's conversions and products (issue 30)
        kp, bias = pd_params(self._pd_base, _host(gain_factor).astype(np.float64))
        # whole arrays to the host once: indexing tensors world by world cost ~10 us a field (issue 30)
        rows = zip(_host(ids).tolist(), _host(base_mass).tolist(), kp, bias, _host(friction).tolist())
        for i, mass, kp_i, bias_i, mu in rows:
            self._write_world(i, mass, kp_i, bias_i, mu)

    def set_world_params_masked(self, mask, base_mass, gain_factor, friction) -> None:
        # The env's tensors live on the host: numpy picks the rows for ~1 us an op, where each torch
        # op costs ~5 (nonzero, four gathers), on most steps of a small CPU env (issue 30).
        ids = np.flatnonzero(mask.numpy())
        if ids.size:
            fields = (base_mass, gain_factor, friction)
            self.set_world_params(ids, *(x.numpy()[ids] for x in fields))

    def stage_world_params(self, base_mass, gain_factor, friction) -> None:
        """Every world's next base mass [N], PD gain factor [N] and ground friction [N], as model field
        values in standing host rows; :meth:`apply_staged_params` sets them in the flagged worlds.

        Torch only, no host reads: it runs inside the reset's writes, which backend.compile compiles.
        There the products cost nothing, where the numpy of :meth:`set_world_params_masked` (row
        picks, products, conversions) took ~100 us a reset right after a physics step at 16 worlds
        (issue 30); applying is then row copies alone.
        """
        kp, bias = pd_params(self._pd_base_t, gain_factor.to(torch.device("cpu"), torch.float64))
        self._staged_mass.copy_(base_mass)
        self._staged_kp.copy_(kp)
        self._staged_bias.copy_(bias)
        self._staged_friction.copy_(friction)

    def apply_staged_params(self, mask: torch.Tensor) -> None:
        """Set the staged field values (:meth:`stage_world_params`) in the worlds flagged in ``mask`` [N]."""
        mass, kp, bias, mu = self._staged_rows
        for i in np.flatnonzero(mask.numpy()).tolist():
            self._write_world(i, mass[i], kp[i], bias[i], mu[i])

    def _write_world(self, i: int, mass, kp, bias, mu) -> None:
        """World ``i``'s base mass, servo gains (gainprm[:, 0], biasprm[:, 1:3]) and ground friction."""
        if self._models is None:
            self._models = [copy.copy(self.model) for _ in range(self.num_envs)]
            # each MjModel field read builds a new numpy view (~1 us): the four each reset writes, once
            self._fields = [
                (m.body_mass, m.actuator_gainprm, m.actuator_biasprm, m.geom_friction) for m in self._models
            ]
        body_mass, gainprm, biasprm, geom_friction = self._fields[i]
        body_mass[1] = mass
        gainprm[:, 0] = kp
        biasprm[:, 1:3] = bias
        geom_friction[self._ground, 0] = mu

    def close(self) -> None:
        """Stop the thread pool."""
        self._pool.close()

    def __del__(self):
        pool = getattr(self, "_pool", None)
        if pool is not None:
            pool.close()

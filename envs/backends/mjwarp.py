"""MuJoCo Warp backend: one control step's sub-steps captured once in a CUDA graph, zero-copy torch views."""

from __future__ import annotations

import mujoco
import torch

from ampbench.envs.backends.base import PhysicsBackend, pd_base, pd_params
from ampbench.envs.go2.model import ground_geom_ids

# Model fields that get one row per world (domain randomisation); others stay shared.
BATCHED_FIELDS = ("body_mass", "geom_friction", "actuator_gainprm", "actuator_biasprm")


def _resolve_device(device: str) -> str:
    """Warp device string for backend.device; CUDA is required unless 'cpu' is asked for explicitly."""
    if device == "cpu":
        return "cpu"
    if not torch.cuda.is_available():
        raise ValueError(
            f"backend=mjwarp with backend.device={device!r} needs CUDA, which is not available; "
            "use backend=mujoco, or backend.device=cpu (slow, for tests)"
        )
    if device in ("auto", "cuda"):
        return f"cuda:{torch.cuda.current_device()}"
    if device.startswith("cuda:"):
        return device
    raise ValueError(f"unknown backend.device {device!r} (expected auto, cpu, cuda or cuda:N)")


class MjwarpBackend(PhysicsBackend):
    """N worlds in one mujoco_warp Data; ``step()`` replays a captured graph of ``nsub`` mjw.step calls."""

    name = "mjwarp"

    def __init__(
        self,
        model: mujoco.MjModel,
        num_envs: int,
        nsub: int,
        device: str = "auto",
        nconmax: int = 0,
        njmax: int = 0,
        cuda_graph: bool = True,
    ):
        super().__init__(model, num_envs, nsub)
        import mujoco_warp as mjw
        import warp as wp

        wp.config.quiet = True
        self._wp, self._mjw = wp, mjw
        self._wp_device = _resolve_device(device)
        data = mujoco.MjData(model)
        if model.nkey:
            mujoco.mj_resetDataKeyframe(model, data, 0)
        with wp.ScopedDevice(self._wp_device):
            self.m = mjw.put_model(model, batch_sizes={f: num_envs for f in BATCHED_FIELDS})
            self.d = mjw.put_data(model, data, nworld=num_envs, nconmax=nconmax or None, njmax=njmax or None)
        # Solver and line-search iterations are capped on purpose (speed, guarded by the parity test): a
        # device printf per world per sub-step would flood the log. Size overflows still print.
        quiet = mjw.OverflowType.ITERATIONS | mjw.OverflowType.LS_ITERATIONS
        self.m.opt.warn_overflow = int(mjw.OverflowType.ALL & ~quiet)
        # Zero-copy views: torch tensors aliasing warp arrays.
        self.qpos, self.qvel = wp.to_torch(self.d.qpos), wp.to_torch(self.d.qvel)
        self.ctrl, self.sensordata = wp.to_torch(self.d.ctrl), wp.to_torch(self.d.sensordata)
        self.mocap_pos, self.mocap_quat = wp.to_torch(self.d.mocap_pos), wp.to_torch(self.d.mocap_quat)
        self._warm = wp.to_torch(self.d.qacc_warmstart)
        self._mass = wp.to_torch(self.m.body_mass)
        self._friction = wp.to_torch(self.m.geom_friction)
        self._gain = wp.to_torch(self.m.actuator_gainprm)
        self._bias = wp.to_torch(self.m.actuator_biasprm)
        self._ground = torch.as_tensor(ground_geom_ids(model), device=self.qpos.device)
        self._pd_base = pd_base(model, self._gain.dtype, self.qpos.device)
        self._graph = None
        if self._wp_device.startswith("cuda"):
            self._stream = wp.get_stream(self._wp_device)
        if cuda_graph and self._wp_device.startswith("cuda"):
            self._substeps()  # compile and warm up outside the capture
            with wp.ScopedCapture(self._wp_device) as cap:
                self._substeps()
            self._graph = cap.graph
        wp.synchronize_device(self._wp_device)  # uploads and warm-up done before torch touches the views

    def _substeps(self) -> None:
        with self._wp.ScopedDevice(self._wp_device):
            for _ in range(self.nsub):
                self._mjw.step(self.m, self.d)

    @property
    def device(self) -> torch.device:
        return self.qpos.device

    @property
    def device_name(self) -> str:
        if self._wp_device.startswith("cuda"):
            return f"{torch.cuda.get_device_name(self.qpos.device)} (MuJoCo Warp)"
        return "cpu (MuJoCo Warp, CPU device)"

    def step(self) -> None:
        if not self._wp_device.startswith("cuda"):
            self._substeps()
            return
        # Torch writes ctrl/qpos on its current stream, warp runs on its own: order them with events.
        torch_stream = self._wp.stream_from_torch(torch.cuda.current_stream(self.qpos.device))
        self._stream.wait_stream(torch_stream)
        if self._graph is not None:
            self._wp.capture_launch(self._graph, stream=self._stream)
        else:
            with self._wp.ScopedStream(self._stream):
                self._substeps()
        torch_stream.wait_stream(self._stream)

    def set_world_params(self, ids, base_mass, gain_factor, friction) -> None:
        mask = torch.zeros(self.num_envs, dtype=torch.bool, device=self.device)
        mask[ids.to(self.device)] = True

        def full(x, like):
            return torch.zeros(self.num_envs, dtype=like.dtype, device=self.device).index_put_(
                (ids.to(self.device),), x.to(self.device, like.dtype)
            )

        self.set_world_params_masked(
            mask, full(base_mass, self._mass), full(gain_factor, self._gain), full(friction, self._friction)
        )

    def set_world_params_masked(self, mask, base_mass, gain_factor, friction) -> None:
        # torch.where on the zero-copy views: fixed shapes, no host sync, so resets can be graph-captured.
        m = mask.to(self.device)
        kp, bias = pd_params(self._pd_base, gain_factor.to(self.device, self._gain.dtype))
        self._mass[:, 1] = torch.where(m, base_mass.to(self.device, self._mass.dtype), self._mass[:, 1])
        self._gain[:, :, 0] = torch.where(m[:, None], kp, self._gain[:, :, 0])
        self._bias[:, :, 1:3] = torch.where(m[:, None, None], bias, self._bias[:, :, 1:3])
        fr = friction.to(self.device, self._friction.dtype)[:, None]
        self._friction[:, self._ground, 0] = torch.where(m[:, None], fr, self._friction[:, self._ground, 0])

    def reset_warmstart_masked(self, mask: torch.Tensor) -> None:
        self._warm.masked_fill_(mask.to(self.device)[:, None], 0.0)

    def param_tensors(self) -> list[torch.Tensor]:
        return [self._mass, self._gain, self._bias, self._friction, self._warm]

    def peak_memory_bytes(self) -> int | None:
        # Warp's arrays (model, data, contact and constraint buffers) come from its own CUDA memory
        # pool, which torch's peak counters never see: 4 AMP+SAC runs on wave terrain ran out of an
        # H100 whose packing check had counted only torch's reserve (2026-12-22).
        wp = self._wp
        if not self._wp_device.startswith("cuda") or not wp.is_mempool_enabled(self._wp_device):
            return None
        return int(wp.get_mempool_used_mem_high(self._wp_device))

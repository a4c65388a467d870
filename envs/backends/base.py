"""The physics-backend interface shared by MuJoCo C (CPU) and MuJoCo Warp, and the backend factory."""

from __future__ import annotations

import abc

import mujoco
import torch

from ampbench.envs.config import BackendConfig

BACKENDS = ("auto", "mujoco", "mjwarp")


class PhysicsBackend(abc.ABC):
    """N worlds of one model; state and controls are torch tensors that alias the simulator's memory.

    ``qpos`` [N, nq], ``qvel`` [N, nv], ``ctrl`` [N, nu] and ``sensordata`` [N, nsensordata] are
    views: writing ``qpos``/``qvel`` rows resets worlds, writing ``ctrl`` sets the servo targets, and
    ``step()`` advances every world by ``nsub`` physics steps of the model's timestep.
    ``mocap_pos`` [N, nmocap, 3] and ``mocap_quat`` [N, nmocap, 4] (wxyz) place the mocap bodies
    (the surface planes, envs/surface_planes.py) for the next ``step()``.
    """

    name: str
    qpos: torch.Tensor
    qvel: torch.Tensor
    ctrl: torch.Tensor
    sensordata: torch.Tensor
    mocap_pos: torch.Tensor
    mocap_quat: torch.Tensor
    # Whether resets stage every world's randomised fields inside their tensor work
    # (stage_world_params) and apply the flagged worlds' after it (apply_staged_params), rather than
    # set_world_params_masked: MuJoCo C, whose per-world models are written from the host.
    stages_params: bool = False

    def __init__(self, model: mujoco.MjModel, num_envs: int, nsub: int):
        if num_envs <= 0:
            raise ValueError(f"num_envs must be positive, got {num_envs}")
        self.model, self.num_envs, self.nsub = model, num_envs, nsub

    @property
    @abc.abstractmethod
    def device(self) -> torch.device:
        """Device of the state tensors."""

    @property
    @abc.abstractmethod
    def device_name(self) -> str:
        """Human-readable name of the hardware the physics runs on."""

    @abc.abstractmethod
    def step(self) -> None:
        """Advance all worlds by ``nsub`` physics steps with the current ``ctrl``."""

    @abc.abstractmethod
    def set_world_params(
        self, ids: torch.Tensor, base_mass: torch.Tensor, gain_factor: torch.Tensor, friction: torch.Tensor
    ) -> None:
        """Per-world base mass (kg), PD gain factor and ground friction for worlds ``ids``."""

    @property
    def diverged(self) -> torch.Tensor:
        """[N] bool: worlds the simulator itself reset during the last step (NaN checks cover the rest)."""
        return torch.zeros(self.num_envs, dtype=torch.bool, device=self.device)

    def set_world_params_masked(
        self, mask: torch.Tensor, base_mass: torch.Tensor, gain_factor: torch.Tensor, friction: torch.Tensor
    ) -> None:
        """Like set_world_params for the worlds where ``mask`` [N] is set; arguments hold all N worlds."""
        ids = mask.nonzero().squeeze(-1)
        self.set_world_params(ids, base_mass[ids], gain_factor[ids], friction[ids])

    def reset_warmstart_masked(self, mask: torch.Tensor) -> None:
        """Forget solver warm-start data of the worlds where ``mask`` [N] (on the env's device) is set;
        no-op where none is kept."""

    def param_tensors(self) -> list[torch.Tensor]:
        """Tensors (besides qpos/qvel) that resets write in place: per-world model fields, warm-start."""
        return []

    def peak_memory_bytes(self) -> int | None:
        """GPU memory the simulator allocated beside torch's allocator at its peak (None: none or unknown)."""
        return None


def pd_base(model: mujoco.MjModel, dtype: torch.dtype, device) -> tuple[torch.Tensor, torch.Tensor]:
    """Nominal (gainprm[:, 0], biasprm[:, 1:3]) of the position servos, as tensors made once.

    Made once per backend: converting the numpy arrays on every reset would be a host-to-device
    copy inside the CUDA-graph-captured reset, which capture refuses.
    """
    kp = torch.as_tensor(model.actuator_gainprm[:, 0], dtype=dtype, device=device)
    bias = torch.as_tensor(model.actuator_biasprm[:, 1:3], dtype=dtype, device=device)
    return kp, bias


def pd_params(base, gain_factor):
    """Scaled (gainprm[:, :, 0], biasprm[:, :, 1:3]) of position servos for per-world gain factors [K].

    A [K, 2, nu] factor scales Kp and Kd per joint apart (env.randomization.kp_factor / kd_factor).
    Torch tensors or numpy arrays alike (the MuJoCo C backend scales a reset's few rows in numpy).
    """
    kp, bias = base
    if gain_factor.ndim == 3:  # [K, 2, nu] -> [K, nu, 2]: (Kp factor, Kd factor) along bias's last axis
        return gain_factor[:, 0] * kp, gain_factor.swapaxes(1, 2) * bias
    return gain_factor[:, None] * kp, gain_factor[:, None, None] * bias


def resolve_backend_name(cfg: BackendConfig) -> str:
    """'auto' -> 'mjwarp' with CUDA, else 'mujoco'; unknown names raise ValueError."""
    if cfg.name not in BACKENDS:
        raise ValueError(f"unknown backend {cfg.name!r} (expected one of {list(BACKENDS)})")
    if cfg.name == "auto":
        return "mjwarp" if torch.cuda.is_available() else "mujoco"
    return cfg.name


def make_backend(cfg: BackendConfig, model: mujoco.MjModel, num_envs: int, nsub: int) -> PhysicsBackend:
    """Build the configured backend for ``model`` with ``num_envs`` worlds."""
    name = resolve_backend_name(cfg)
    if name == "mujoco":
        from ampbench.envs.backends.mujoco_cpu import MujocoBackend

        return MujocoBackend(model, num_envs, nsub, threads=cfg.threads)
    from ampbench.envs.backends.mjwarp import MjwarpBackend

    return MjwarpBackend(
        model,
        num_envs,
        nsub,
        device=cfg.device,
        nconmax=cfg.nconmax,
        njmax=cfg.njmax,
        cuda_graph=cfg.cuda_graph,
    )

"""Builds the Go2 scene (robot + flat ground or wave heightfield) and computes its kinematics in torch."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
import torch

from ampbench.envs import rotations
from ampbench.envs.surface_planes import PLANE_NAMES, add_surface_planes
from ampbench.envs.go2 import robot

GO2_XML = Path(__file__).with_name("go2.xml")
GROUND_FRICTION = 1.0  # nominal ground friction when randomisation is off
# Sensor layout of go2.xml (touch sensors report the summed normal force inside each site).
SENSOR_FOOT = slice(0, 4)
SENSOR_THIGH = slice(4, 8)
SENSOR_CALF = slice(8, 12)
SENSOR_BASE = slice(12, 13)
SENSOR_TORQUE = slice(13, 25)


@dataclass(frozen=True)
class SolverOptions:
    """Solver settings applied to the compiled model (the speed knobs; the parity test guards them)."""

    iterations: int = 10
    ls_iterations: int = 20
    cone: str = "pyramidal"
    integrator: str = "Euler"


def build_spec(
    hfield: "np.ndarray | None" = None,
    hfield_extent: tuple = (1.0, 1.0, 0.1),
    hfield_center: tuple = (0.0, 0.0),
    surface_planes: bool = False,
) -> mujoco.MjSpec:
    """Robot plus a ground plane, plus an optional heightfield (nrow x ncol heights in metres >= 0).

    ``surface_planes``: each robot collision geom touches a mocap plane of its own instead of the
    ground (envs/surface_planes.py).
    """
    spec = mujoco.MjSpec.from_file(str(GO2_XML))
    # Ground has priority over robot geoms so that its (randomised) friction governs every contact.
    spec.worldbody.add_geom(
        name="ground",
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[0, 0, 0.05],
        pos=[0, 0, -0.0005 if hfield is not None else 0.0],
        contype=1,
        conaffinity=0,
        priority=1,
        condim=3,
        friction=[GROUND_FRICTION, 0.005, 0.0001],
    )
    if hfield is not None:
        if hfield.ndim != 2 or hfield.min() < 0:
            raise ValueError(f"heightfield must be a 2-D array of heights >= 0, got shape {hfield.shape}")
        zmax = max(float(hfield.max()), 1e-4)
        hf = spec.add_hfield(
            name="terrain",
            nrow=hfield.shape[0],
            ncol=hfield.shape[1],
            size=[hfield_extent[0], hfield_extent[1], zmax, hfield_extent[2]],
        )
        hf.userdata = (hfield / zmax).astype(np.float32).ravel().tolist()
        spec.worldbody.add_geom(
            name="terrain",
            type=mujoco.mjtGeom.mjGEOM_HFIELD,
            hfieldname="terrain",
            pos=[hfield_center[0], hfield_center[1], 0.0],
            contype=1,
            conaffinity=0,
            priority=1,
            condim=3,
            friction=[GROUND_FRICTION, 0.005, 0.0001],
        )
    if surface_planes:
        add_surface_planes(spec, [GROUND_FRICTION, 0.005, 0.0001])
    return spec


def compile_model(spec: mujoco.MjSpec, solver: SolverOptions = SolverOptions()) -> mujoco.MjModel:
    """Compile a spec and apply the solver options."""
    model = spec.compile()
    model.opt.iterations = solver.iterations
    model.opt.ls_iterations = solver.ls_iterations
    cones = {"pyramidal": mujoco.mjtCone.mjCONE_PYRAMIDAL, "elliptic": mujoco.mjtCone.mjCONE_ELLIPTIC}
    integrators = {
        "Euler": mujoco.mjtIntegrator.mjINT_EULER,
        "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
    }
    if solver.cone not in cones:
        raise ValueError(f"unknown cone {solver.cone!r} (expected one of {sorted(cones)})")
    if solver.integrator not in integrators:
        raise ValueError(f"unknown integrator {solver.integrator!r} (expected one of {sorted(integrators)})")
    model.opt.cone = cones[solver.cone]
    model.opt.integrator = integrators[solver.integrator]
    return model


def ground_geom_ids(model: mujoco.MjModel) -> list[int]:
    """Ids of the ground geoms (plane; on wave terrain the heightfield and any surface planes)."""
    names = ("ground", "terrain", *PLANE_NAMES)
    return [i for i in range(model.ngeom) if model.geom(i).name in names]


class TorchKinematics:
    """Forward kinematics of a MuJoCo hinge-joint tree on a free base, in torch, from qpos alone.

    Used instead of the backends' xpos so that every backend reports poses of the *current* state
    (after mj_step, xpos lags qpos by one sub-step) and both backends share one definition.
    """

    def __init__(self, model: mujoco.MjModel, device: torch.device):
        self.body_names = [model.body(i).name for i in range(1, model.nbody)]
        self.parent = [int(model.body_parentid[i]) for i in range(model.nbody)]
        self.body_pos = torch.as_tensor(model.body_pos, dtype=torch.float32, device=device)
        self.body_quat = torch.as_tensor(model.body_quat, dtype=torch.float32, device=device)
        self.jnt = [int(model.body_jntadr[i]) if model.body_jntnum[i] else -1 for i in range(model.nbody)]
        self.qadr = [int(model.jnt_qposadr[j]) if j >= 0 else -1 for j in self.jnt]
        self.axis = torch.as_tensor(model.jnt_axis, dtype=torch.float32, device=device)
        feet = [model.geom(name) for name in robot.FOOT_NAMES]
        self.foot_body = [int(g.bodyid[0]) - 1 for g in feet]
        # a device index: indexing with a Python list would copy a CPU index tensor to the GPU on
        # every call, which CUDA-graph capture of the task code refuses
        self.foot_index = torch.tensor(self.foot_body, dtype=torch.long, device=device)
        self.foot_offset = torch.as_tensor(
            np.stack([g.pos for g in feet]), dtype=torch.float32, device=device
        )

    def bodies(self, qpos: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """World positions [N, B, 3] and orientations [N, B, 4] (wxyz) of every body except the world."""
        n = qpos.shape[0]
        pos = [torch.zeros(n, 3, device=qpos.device), qpos[:, 0:3]]
        quat = [torch.zeros(n, 4, device=qpos.device), rotations.quat_normalize(qpos[:, 3:7])]
        for b in range(2, len(self.parent)):
            p = self.parent[b]
            q = rotations.quat_mul(quat[p], self.body_quat[b].expand(n, 4))
            if self.jnt[b] >= 0:
                hinge = rotations.quat_from_axis_angle(
                    self.axis[self.jnt[b]].expand(n, 3), qpos[:, self.qadr[b]]
                )
                q = rotations.quat_mul(q, hinge)
            pos.append(pos[p] + rotations.quat_rotate(quat[p], self.body_pos[b].expand(n, 3)))
            quat.append(q)
        return torch.stack(pos[1:], dim=1), torch.stack(quat[1:], dim=1)

    def feet(self, body_pos: torch.Tensor, body_quat: torch.Tensor) -> torch.Tensor:
        """World positions [N, 4, 3] of the foot sphere centres."""
        idx = self.foot_index
        offset = self.foot_offset.expand_as(body_pos[:, idx])
        return body_pos[:, idx] + rotations.quat_rotate(body_quat[:, idx], offset)


def _rot(axis: int, angle: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
    """Rotate v [..., 3] about the x (axis=0) or y (axis=1) axis by angle [...]."""
    c, s = torch.cos(angle), torch.sin(angle)
    x, y, z = v.unbind(-1)
    if axis == 0:
        return torch.stack((x, c * y - s * z, s * y + c * z), dim=-1)
    return torch.stack((c * x + s * z, y, -s * x + c * z), dim=-1)


class LegKinematics:
    """Foot centres in the base frame from joint angles, all four legs at once (hip x, thigh y, calf y)."""

    def __init__(self, model: mujoco.MjModel, device: torch.device):
        def rows(suffix):
            ids = [model.body(f"{leg}_{suffix}").id for leg in robot.LEGS]
            if not np.allclose(model.body_quat[ids], [1, 0, 0, 0]):
                raise ValueError(f"LegKinematics expects unrotated {suffix} bodies")
            return torch.as_tensor(model.body_pos[ids], dtype=torch.float32, device=device)

        self.hip, self.thigh, self.calf = rows("hip"), rows("thigh"), rows("calf")
        feet = np.stack([model.geom(n).pos for n in robot.FOOT_NAMES])
        self.foot = torch.as_tensor(feet, dtype=torch.float32, device=device)

        def centres(suffix):
            return torch.as_tensor(
                np.stack([model.geom(f"{leg}_{suffix}").pos for leg in robot.LEGS]),
                dtype=torch.float32,
                device=device,
            )

        self.thigh_geom, self.calf_geom = centres("thigh_geom"), centres("calf_geom")

    def feet(self, joint_pos: torch.Tensor) -> torch.Tensor:
        """[N, 4, 3] foot centres relative to the base, base frame, for joint_pos [N, 12]."""
        q = joint_pos.reshape(-1, 4, 3)
        p = self.calf + _rot(1, q[..., 2], self.foot.expand(q.shape[0], 4, 3))
        p = self.thigh + _rot(1, q[..., 1], p)
        return self.hip + _rot(0, q[..., 0], p)

    def points(self, joint_pos: torch.Tensor) -> torch.Tensor:
        """[N, 4, 3, 3] centres of each leg's thigh geom, calf geom and foot, base frame."""
        q = joint_pos.reshape(-1, 4, 3)
        n = q.shape[0]

        def angle(j: int, k: int) -> torch.Tensor:  # joint j's angle for k points of each leg
            return q[..., j, None].expand(n, 4, k)

        in_calf = torch.stack((self.calf_geom, self.foot), 1).expand(n, 4, 2, 3)
        p = self.calf[:, None] + _rot(1, angle(2, 2), in_calf)  # calf geom and foot, thigh frame
        p = torch.cat((self.thigh_geom[:, None].expand(n, 4, 1, 3), p), 2)
        p = self.thigh[:, None] + _rot(1, angle(1, 3), p)
        return self.hip[:, None] + _rot(0, angle(0, 3), p)

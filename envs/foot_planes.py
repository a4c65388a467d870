"""Foot contacts on the terrain's own surface: one tangent plane per foot, moved every control step.

Why not the heightfield. MuJoCo (C and Warp) collides a convex geom with a heightfield as with a
union of triangular prisms, one penetration test per prism. A foot sphere landing at 1-2 m/s sinks
1-2 cm into the soft contact; its cap then overlaps the neighbouring prisms too, and for those the
shortest way out is sideways, through the shared wall. That gives contacts with horizontal normals
(480 N against a 870 N landing on a plane) that push the foot sideways and, with friction scaled by
normal force, hold it: on a perfectly flat heightfield (the wave terrain's level 0) random actions
read a `feet_contact_forces` term of -49 per step against -2.4 on a plane
(scripts/wave_contact_check.py, docs/results.md). Finer cells make it worse, stiffer contacts only
smaller; neither backend filters internal prism walls.

What is done instead (``terrain.foot_contact=surface``). Each foot collides only with a plane of
its own (a mocap body; contype/conaffinity bits pair foot i with plane i), and no longer with the
heightfield, which still carries the other geoms and the picture. Before each control step the
plane is put at the terrain's surface point under the foot, tilted to the surface normal there
(central differences of the terrain's ``height_at``). Within a control step a foot moves a few cm,
and a tangent plane's error is second order in that distance: at the wave's shortest wavelength
(0.4 m) and largest amplitude (1.5 cm), 3 cm of travel gives 0.8 mm.
"""

from __future__ import annotations

import mujoco
import torch

from ampbench.envs import rotations
from ampbench.envs.go2 import robot

FOOT_CONTACTS = ("surface", "hfield")
PLANE_NAMES = tuple(f"{leg}_foot_plane" for leg in robot.LEGS)
FD_STEP = 0.01  # m: central-difference step for the surface normal (slope error 0.4 % at 0.4 m waves)


def add_foot_planes(spec: mujoco.MjSpec, friction: list[float]) -> None:
    """Give each foot a mocap plane of its own and take the feet off every other ground geom."""
    for i, (foot, plane) in enumerate(zip(robot.FOOT_NAMES, PLANE_NAMES)):
        bit = 1 << (i + 1)  # bit 0 is the ground's (contype 1): robot geoms have conaffinity 1
        spec.geom(foot).conaffinity = bit
        body = spec.worldbody.add_body(name=plane, mocap=True)
        body.add_geom(
            name=plane,
            type=mujoco.mjtGeom.mjGEOM_PLANE,
            size=[0, 0, 0.05],
            contype=bit,
            conaffinity=0,
            priority=1,
            condim=3,
            friction=friction,
            group=5,  # never drawn: MuJoCo's viewer shows groups 0-2 by default
            rgba=[0, 0, 0, 0],
        )


def stencil(device, step: float = FD_STEP) -> torch.Tensor:
    """[5, 2] xy offsets: the point, then +-step along x and y (made once: no host copy per step)."""
    return torch.tensor([[0, 0], [step, 0], [-step, 0], [0, step], [0, -step]], device=device)


def plane_poses(
    xy: torch.Tensor, height_at, offsets: torch.Tensor, d: float = FD_STEP
) -> tuple[torch.Tensor, torch.Tensor]:
    """Tangent planes of ``height_at`` at xy [..., 2] (``offsets``: :func:`stencil` of step ``d``):
    positions [..., 3] and wxyz quaternions [..., 4]."""
    shape = xy.shape[:-1]
    h = height_at((xy.reshape(-1, 1, 2) + offsets).reshape(-1, 2)).reshape(-1, 5)
    slope_x, slope_y = (h[:, 1] - h[:, 2]) / (2 * d), (h[:, 3] - h[:, 4]) / (2 * d)
    # The rotation taking +z to the normal n = (-sx, -sy, 1) / |.|: q = (1 + n_z, -n_y, n_x, 0) / |.|.
    norm = torch.sqrt(1 + slope_x**2 + slope_y**2)
    nx, ny, nz = -slope_x / norm, -slope_y / norm, 1 / norm
    quat = rotations.quat_normalize(torch.stack((1 + nz, -ny, nx, torch.zeros_like(nz)), -1))
    pos = torch.cat((xy.reshape(-1, 2), h[:, :1]), -1)
    return pos.reshape(*shape, 3), quat.reshape(*shape, 4)


class FootPlanes:
    """Places each world's four foot planes on the terrain under the feet of the current state."""

    def __init__(self, model: mujoco.MjModel, terrain, legs, device: torch.device):
        ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, n) for n in PLANE_NAMES]
        if min(ids) < 0:
            raise ValueError("the model has no foot planes (terrain.foot_contact=surface builds them)")
        self.mocap = [int(model.body_mocapid[i]) for i in ids]
        if self.mocap != list(range(self.mocap[0], self.mocap[0] + 4)):
            raise ValueError(f"foot planes must be consecutive mocap bodies, got mocap ids {self.mocap}")
        self.first = self.mocap[0]
        self.terrain, self.legs = terrain, legs
        self.offsets = stencil(device)

    def place(self, qpos: torch.Tensor, mocap_pos: torch.Tensor, mocap_quat: torch.Tensor) -> None:
        """Write the planes under the feet of state qpos [N, nq] into the backend's mocap views."""
        q = qpos.float()
        base_quat = rotations.quat_normalize(q[:, 3:7])
        foot = self.legs.feet(q[:, 7:19])  # [N, 4, 3] base frame
        world = q[:, None, 0:3] + rotations.quat_rotate(base_quat[:, None].expand(-1, 4, 4), foot)
        pos, quat = plane_poses(world[..., :2], self.terrain.height_at, self.offsets)
        sl = slice(self.first, self.first + 4)
        mocap_pos[:, sl] = pos.to(mocap_pos.dtype)
        mocap_quat[:, sl] = quat.to(mocap_quat.dtype)

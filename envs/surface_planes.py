"""Robot-terrain contacts on the terrain's own surface: one tangent plane per collision geom, moved
every control step (``terrain.contact=surface``, the default on wave and author terrain).

Why not the heightfield. MuJoCo (C and Warp) collides a convex geom with a heightfield as with a
union of triangular prisms, one penetration test per prism. A foot sphere landing at 1-2 m/s sinks
1-2 cm into the soft contact; its cap then overlaps the neighbouring prisms too, and for those the
shortest way out is sideways, through the shared wall. That gives contacts with horizontal normals
(480 N against a 870 N landing on a plane) that push the foot sideways and, with friction scaled by
normal force, hold it: on a perfectly flat heightfield (the wave terrain's level 0) random actions
read a `feet_contact_forces` term of -49 per step against -2.4 on a plane
(scripts/wave_contact_check.py, docs/results.md). Finer cells make it worse, stiffer contacts only
smaller; neither backend filters internal prism walls. MuJoCo Warp adds its own failure: a thigh
box meeting the prisms can get a contact 1 m deep, and the world explodes (100 steps of random
actions: 19 of 256 worlds on its CPU device, 947 resets in 4096 worlds on an H100; MuJoCo C none).

What is done instead. Each of the robot's collision geoms (``robot.COLLISION_GEOMS``) collides only
with a plane of its own (a mocap body; contype/conaffinity bits pair geom i with plane i), and no
longer with the heightfield, which stays in the model as the picture of the terrain. Before each
control step each plane is put at the terrain's surface point under its geom's centre, tilted to
the surface normal there (central differences of the terrain's ``height_at``). Within a control
step a foot moves a few cm, and a tangent plane's error is second order in that distance: at the
wave's shortest wavelength (0.4 m) and largest amplitude (1.5 cm), 3 cm of travel gives 0.8 mm.
Geoms larger than a foot meet the plane of their centre over their whole length: a thigh's end
(0.11 m away) can be 1.8 cm off the surface there, the trunk's (0.19 m) 3 cm. Those contacts end
or penalise episodes (falls, knees down); the feet carry the walk.
"""

from __future__ import annotations

import mujoco
import torch

from ampbench.envs import rotations
from ampbench.envs.go2 import robot

CONTACTS = ("surface", "hfield")
PLANE_NAMES = tuple(f"{geom}_plane" for geom in robot.COLLISION_GEOMS)
FD_STEP = 0.01  # m: central-difference step for the surface normal (slope error 0.4 % at 0.4 m waves)


def add_surface_planes(spec: mujoco.MjSpec, friction: list[float]) -> None:
    """Give each robot collision geom a mocap plane of its own and take it off every other ground geom."""
    for i, (geom, plane) in enumerate(zip(robot.COLLISION_GEOMS, PLANE_NAMES)):
        bit = 1 << (i + 1)  # bit 0 is the ground's (contype 1): robot geoms have conaffinity 1
        spec.geom(geom).conaffinity = bit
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


def plane_poses(xy: torch.Tensor, height_at, offsets: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Tangent planes of ``height_at`` at xy [..., 2] (``offsets``: a :func:`stencil`): positions
    [..., 3] and wxyz quaternions [..., 4]."""
    shape = xy.shape[:-1]
    h = height_at((xy.reshape(-1, 1, 2) + offsets).reshape(-1, 2)).reshape(-1, 5)
    span = offsets[1, 0] - offsets[2, 0]  # 2 x the step, read from the stencil on its device: no sync
    slope_x, slope_y = (h[:, 1] - h[:, 2]) / span, (h[:, 3] - h[:, 4]) / span
    # The rotation taking +z to the normal n = (-sx, -sy, 1) / |.|: q = (1 + n_z, -n_y, n_x, 0) / |.|.
    norm = torch.sqrt(1 + slope_x**2 + slope_y**2)
    nx, ny, nz = -slope_x / norm, -slope_y / norm, 1 / norm
    quat = rotations.quat_normalize(torch.stack((1 + nz, -ny, nx, torch.zeros_like(nz)), -1))
    pos = torch.cat((xy.reshape(-1, 2), h[:, :1]), -1)
    return pos.reshape(*shape, 3), quat.reshape(*shape, 4)


class SurfacePlanes:
    """Places each world's planes on the terrain under the collision geoms of the current state."""

    def __init__(self, model: mujoco.MjModel, terrain, legs, device: torch.device):
        ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, n) for n in PLANE_NAMES]
        if min(ids) < 0:
            raise ValueError("the model has no surface planes (terrain.contact=surface builds them)")
        mocap = [int(model.body_mocapid[i]) for i in ids]
        if mocap != list(range(mocap[0], mocap[0] + len(ids))):
            raise ValueError(f"surface planes must be consecutive mocap bodies, got mocap ids {mocap}")
        self.planes = slice(mocap[0], mocap[0] + len(ids))
        self.terrain, self.legs = terrain, legs
        self.offsets = stencil(device)

    def centres(self, qpos: torch.Tensor) -> torch.Tensor:
        """World positions [N, 13, 3] of the collision geoms' centres, in ``COLLISION_GEOMS`` order."""
        q = qpos.float()
        base_quat = rotations.quat_normalize(q[:, 3:7])
        legs = self.legs.points(q[:, 7:19]).flatten(1, 2)  # [N, 12, 3] base frame: thigh, calf, foot
        world = q[:, None, 0:3] + rotations.quat_rotate(base_quat[:, None].expand(-1, 12, 4), legs)
        return torch.cat((q[:, None, 0:3], world), 1)  # the trunk's centre is the base origin

    def place(self, qpos: torch.Tensor, mocap_pos: torch.Tensor, mocap_quat: torch.Tensor) -> None:
        """Write the planes under the geoms of state qpos [N, nq] into the backend's mocap views."""
        pos, quat = plane_poses(self.centres(qpos)[..., :2], self.terrain.height_at, self.offsets)
        mocap_pos[:, self.planes] = pos.to(mocap_pos.dtype)
        mocap_quat[:, self.planes] = quat.to(mocap_quat.dtype)

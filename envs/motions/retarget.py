"""Retargeting a keypoint clip (dog mocap) to a Go2 motion clip.

Steps (the paper's "Reference Data Processing"): paw targets relative to the dog's hips in
the dog's root frame; an affine map per leg (per-axis scale S, foot offset b) onto the Go2's
hips; analytic leg IK with joint limits; finite-difference velocities at the clip's rate in
the base frame; base height set so that planted feet rest on the ground (centre at FOOT_RADIUS).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np
from scipy.spatial.transform import Rotation

from ampbench.envs.go2 import robot
from ampbench.envs.motions.clip import KeypointClip, MotionClip
from ampbench.envs.motions.kinematics import forward_kinematics, inverse_kinematics


@dataclass
class RetargetConfig:
    """How dog keypoints map onto the Go2."""

    scale: Optional[list[float]] = None  # per-axis (x, y, z) scale; None: uniform, from stance_depth
    stance_depth: float = 0.30  # Go2 hip-to-foot-centre depth the dog's mean depth maps to (m)
    foot_offset: Optional[list[list[float]]] = (
        None  # [4][3] base-frame offset b per leg; None: under the thigh joint
    )
    contact_height: float = 0.005  # foot centre within this of FOOT_RADIUS counts as contact (m)


def rotation(quat_wxyz: np.ndarray) -> Rotation:
    """scipy Rotation of wxyz quaternions."""
    return Rotation.from_quat(quat_wxyz, scalar_first=True)


def paw_relative_to_hips(clip: KeypointClip) -> np.ndarray:
    """Paw minus hip keypoint per leg, in the dog's root frame: [T, 4, 3]."""
    rel_world = clip.keypoints[:, :, 2] - clip.keypoints[:, :, 0]
    inv = rotation(clip.root_quat).inv()
    return np.stack([inv.apply(rel_world[:, leg]) for leg in range(4)], axis=1)


def resolve_scale(cfg: RetargetConfig, rel: np.ndarray, source: str) -> np.ndarray:
    """Per-axis scale S: configured, or the Go2 stance depth over the dog's mean hip-to-paw depth."""
    if cfg.scale is not None:
        s = np.asarray(cfg.scale, dtype=np.float64)
        if s.shape != (3,) or not np.all(np.isfinite(s)) or np.any(s <= 0):
            raise ValueError(f"{source}: retarget scale must be 3 positive numbers, got {cfg.scale}")
        return s
    depth = float(-rel[..., 2].mean())
    if depth <= 1e-3:
        raise ValueError(f"{source}: paws are not below the hips (mean depth {depth:.4f} m); check the axes")
    return np.full(3, cfg.stance_depth / depth)


def resolve_foot_offset(cfg: RetargetConfig, source: str) -> np.ndarray:
    """Per-leg offset b [4, 3]: default puts the neutral foot under the thigh joint."""
    if cfg.foot_offset is None:
        b = np.zeros((4, 3))
        b[:, 1] = robot.LEG_SIDE * robot.HIP_TO_THIGH_Y
        return b
    b = np.asarray(cfg.foot_offset, dtype=np.float64)
    if b.shape != (4, 3) or not np.all(np.isfinite(b)):
        raise ValueError(
            f"{source}: retarget foot_offset must be 4 x 3 numbers (FL FR RL RR), got {cfg.foot_offset}"
        )
    return b


def finite_difference(x: np.ndarray, dt: float, loop: bool) -> np.ndarray:
    """d/dt along axis 0: central differences; a looping clip wraps (its last frame repeats the first)."""
    if not loop:
        return np.gradient(x, dt, axis=0)
    drift = x[-1] - x[0]  # e.g. the root's advance over one cycle; ~0 for joint angles
    ext = np.concatenate((x[-2:-1] - drift, x, x[1:2] + drift), axis=0)
    return (ext[2:] - ext[:-2]) / (2.0 * dt)


def angular_velocity_world(quat: np.ndarray, dt: float, loop: bool) -> np.ndarray:
    """World-frame angular velocity [T, 3] of orientations by central differences."""
    R = rotation(quat)
    if loop:
        drift = R[-1] * R[0].inv()  # orientation change over one cycle (e.g. a turning clip)
        prev = Rotation.concatenate([drift.inv() * R[-2], R[:-1]])
        nxt = Rotation.concatenate([R[1:], drift * R[1]])
        return (nxt * prev.inv()).as_rotvec() / (2.0 * dt)
    w = np.empty((len(R), 3))
    w[1:-1] = (R[2:] * R[:-2].inv()).as_rotvec() / (2.0 * dt)
    w[0] = (R[1] * R[0].inv()).as_rotvec() / dt
    w[-1] = (R[-1] * R[-2].inv()).as_rotvec() / dt
    return w


def base_velocities(
    root_pos: np.ndarray, root_quat: np.ndarray, dt: float, loop: bool
) -> tuple[np.ndarray, np.ndarray]:
    """Base linear and angular velocities [T, 3] each, in the base frame."""
    R_inv = rotation(root_quat).inv()
    v_world = finite_difference(root_pos, dt, loop)
    w_world = angular_velocity_world(root_quat, dt, loop)
    return R_inv.apply(v_world), R_inv.apply(w_world)


def foot_world(root_pos: np.ndarray, root_quat: np.ndarray, foot_base: np.ndarray) -> np.ndarray:
    """World positions [T, 4, 3] of base-frame foot positions."""
    R = rotation(root_quat)
    return root_pos[:, None, :] + np.stack([R.apply(foot_base[:, leg]) for leg in range(4)], axis=1)


def retarget(clip: KeypointClip, cfg: RetargetConfig, name: str) -> MotionClip:
    """Go2 motion clip of a keypoint clip (see the module docstring for the steps)."""
    rel = paw_relative_to_hips(clip)
    S = resolve_scale(cfg, rel, clip.source)
    b = resolve_foot_offset(cfg, clip.source)
    targets = robot.HIP_OFFSET[None] + S * rel + b[None]

    # Root travel scales like the paws so planted feet stay put. Paw heights are taken in the
    # world instead (scaled height above each paw's lowest point), so a planted paw puts the
    # foot centre exactly FOOT_RADIUS above the ground whatever the dog's hip heights and
    # trunk pitch; the base height shifts so the mean leg depth stays as scaled.
    root_pos = clip.root_pos * S
    R = rotation(clip.root_quat)
    world = foot_world(root_pos, clip.root_quat, targets)
    paw_z = clip.keypoints[:, :, 2, 2]
    world_z = robot.FOOT_RADIUS + S[2] * (paw_z - paw_z.min(axis=0))
    root_pos[:, 2] += (world_z - world[..., 2]).mean()
    world[..., 2] = world_z
    targets = np.stack([R.inv().apply(world[:, leg] - root_pos) for leg in range(4)], axis=1)
    ik = inverse_kinematics(targets)
    foot_base = forward_kinematics(ik.q)
    feet = foot_world(root_pos, clip.root_quat, foot_base)

    dt = 1.0 / clip.fps
    joint_pos = ik.q.reshape(-1, robot.NUM_JOINTS)
    lin, ang = base_velocities(root_pos, clip.root_quat, dt, clip.loop)
    return MotionClip(
        name=name,
        fps=clip.fps,
        loop=clip.loop,
        root_pos=root_pos,
        root_quat=clip.root_quat.copy(),
        joint_pos=joint_pos,
        joint_vel=finite_difference(joint_pos, dt, clip.loop),
        foot_pos=foot_base,
        base_lin_vel=lin,
        base_ang_vel=ang,
        foot_contact=feet[..., 2] - robot.FOOT_RADIUS < cfg.contact_height,
        ik_clamped=ik.clamped,
        source=clip.source,
    )

"""Forward and analytic inverse kinematics of the Go2's 3-DoF legs (numpy, batched, base frame).

Chain per leg (``ampbench.envs.go2.robot``): hip-abduction joint at ``HIP_OFFSET`` (axis x),
thigh joint ``(0, side * HIP_TO_THIGH_Y, 0)`` further (axis y), knee ``(0, 0, -THIGH_LENGTH)``
(axis y), foot centre ``(FOOT_X_OFFSET, 0, -CALF_LENGTH)`` in the calf frame.
Angles are ``[..., 4, 3]`` (legs FL FR RL RR x hip, thigh, calf); points ``[..., 4, 3]`` (xyz).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ampbench.envs.go2 import robot

# The foot's small x offset makes the calf an effective straight link of length R_CALF,
# turned by DELTA about the knee: the planar two-link IK then stays closed-form.
R_CALF = float(np.hypot(robot.CALF_LENGTH, robot.FOOT_X_OFFSET))
DELTA = float(np.arctan2(-robot.FOOT_X_OFFSET, robot.CALF_LENGTH))
LOWER = robot.JOINT_LOWER.reshape(4, 3)
UPPER = robot.JOINT_UPPER.reshape(4, 3)


def _rot_x(angle: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors v [..., 3] about x by angle [...]."""
    c, s = np.cos(angle), np.sin(angle)
    return np.stack((v[..., 0], c * v[..., 1] - s * v[..., 2], s * v[..., 1] + c * v[..., 2]), -1)


def leg_points(q: np.ndarray) -> dict[str, np.ndarray]:
    """Base-frame positions of each leg's hip, thigh joint, knee and foot centre for angles q."""
    q = np.asarray(q, dtype=np.float64)
    q1, q2, q3 = q[..., 0], q[..., 1], q[..., 2]
    side = robot.LEG_SIDE
    zeros = np.zeros_like(q1)
    thigh = np.stack((zeros, side * robot.HIP_TO_THIGH_Y + zeros, zeros), -1)
    knee_v = np.stack((-robot.THIGH_LENGTH * np.sin(q2), zeros, -robot.THIGH_LENGTH * np.cos(q2)), -1)
    phi = q2 + q3
    foot_v = np.stack(
        (
            robot.FOOT_X_OFFSET * np.cos(phi) - robot.CALF_LENGTH * np.sin(phi),
            zeros,
            -robot.FOOT_X_OFFSET * np.sin(phi) - robot.CALF_LENGTH * np.cos(phi),
        ),
        -1,
    )
    hip = np.broadcast_to(robot.HIP_OFFSET, thigh.shape)
    return {
        "hip": hip.copy(),
        "thigh": hip + _rot_x(q1, thigh),
        "knee": hip + _rot_x(q1, thigh + knee_v),
        "foot": hip + _rot_x(q1, thigh + knee_v + foot_v),
    }


def forward_kinematics(q: np.ndarray) -> np.ndarray:
    """Foot centres [..., 4, 3] in the base frame for joint angles q [..., 4, 3]."""
    return leg_points(q)["foot"]


@dataclass
class IKResult:
    """Joint angles [..., 4, 3] and where targets were clamped (unreachable or beyond a limit)."""

    q: np.ndarray
    unreachable: np.ndarray  # [..., 4] bool: the target lay outside the leg's reach
    limited: np.ndarray  # [..., 4, 3] bool: a joint angle was clipped to its range

    @property
    def clamped(self) -> np.ndarray:
        """[..., 4] bool: the leg could not reach its target exactly."""
        return self.unreachable | self.limited.any(-1)


def inverse_kinematics(foot: np.ndarray) -> IKResult:
    """Closed-form joint angles putting each foot centre at ``foot`` [..., 4, 3] (base frame)."""
    # The knee-backward, foot-below-hip branch (the Go2's working posture). Targets out of
    # reach are pulled onto the nearest reachable distance and angles clipped to the joint
    # ranges; both are reported so callers can count them.
    foot = np.asarray(foot, dtype=np.float64)
    p = foot - robot.HIP_OFFSET
    side = robot.LEG_SIDE
    d = robot.HIP_TO_THIGH_Y
    px, py, pz = p[..., 0], p[..., 1], p[..., 2]
    rho2 = py**2 + pz**2
    lateral_short = rho2 < d**2
    z_plane = -np.sqrt(np.maximum(rho2 - d**2, 0.0))
    q1 = np.arctan2(pz, py) - np.arctan2(z_plane, side * d)
    q1 = (q1 + np.pi) % (2 * np.pi) - np.pi

    l1, l2 = robot.THIGH_LENGTH, R_CALF
    dist2 = px**2 + z_plane**2
    cos_psi = (dist2 - l1**2 - l2**2) / (2 * l1 * l2)
    out_of_reach = (cos_psi > 1.0) | (cos_psi < -1.0)
    psi = -np.arccos(np.clip(cos_psi, -1.0, 1.0))
    # clip the knee first so the thigh then aims the shortened/lengthened leg at the target
    q3_raw = psi - DELTA
    q3 = np.clip(q3_raw, LOWER[:, 2], UPPER[:, 2])
    psi = q3 + DELTA
    q2 = np.arctan2(-px, -z_plane) - np.arctan2(l2 * np.sin(psi), l1 + l2 * np.cos(psi))
    # thigh angle can exceed pi (rear legs): wrap into [lower, lower + 2 pi) of its range
    q2 = LOWER[:, 1] + (q2 - LOWER[:, 1]) % (2 * np.pi)

    raw = np.stack((q1, q2, q3_raw), -1)
    q = np.clip(raw, LOWER, UPPER)
    limited = np.abs(q - raw) > 1e-12
    return IKResult(q=q, unreachable=lateral_short | out_of_reach, limited=limited)

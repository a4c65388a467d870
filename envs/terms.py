"""Task reward terms of the paper (legged-gym definitions), each a pure function (state, params) -> Tensor[N].

Every term returns the *unscaled* value; the env multiplies by the term's scale and the control dt.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import torch

CONTACT_THRESHOLD = 1.0  # N: a touch sensor above this counts as a contact


@dataclass
class TaskState:
    """The quantities the reward terms read, one row per world."""

    command: torch.Tensor  # [N] commanded forward velocity (m/s)
    base_lin_vel: torch.Tensor  # [N, 3] base frame
    base_ang_vel: torch.Tensor  # [N, 3] base frame
    base_height: torch.Tensor  # [N] above the terrain under the base
    joint_pos: torch.Tensor  # [N, 12]
    joint_acc: torch.Tensor  # [N, 12] finite difference over one control step
    torques: torch.Tensor  # [N, 12] actuator forces of the last physics sub-step
    foot_force: torch.Tensor  # [N, 4] normal contact force on each foot
    collision_force: torch.Tensor  # [N, K] normal contact force on thighs and calves
    # feet_air_time only (None while its scale is 0): see update_air_time
    foot_air_time: Optional[torch.Tensor] = None  # [N, 4] s in the air, this step included
    foot_first_contact: Optional[torch.Tensor] = None  # [N, 4] bool: the foot lands this step


@dataclass
class TermParams:
    """Constants of the terms (SPEC: sigma 0.25, force limit 100 N, soft limits at 90 % of the range)."""

    tracking_sigma: float
    base_height_target: float
    contact_force_limit: float
    soft_lower: torch.Tensor  # [12]
    soft_upper: torch.Tensor  # [12]


def soft_limits(lower: torch.Tensor, upper: torch.Tensor, soft: float) -> tuple[torch.Tensor, torch.Tensor]:
    """Limits shrunk about each range's middle to ``soft`` of its width."""
    mid, half = (lower + upper) / 2, (upper - lower) / 2 * soft
    return mid - half, mid + half


def update_air_time(air: torch.Tensor, last_contact: torch.Tensor, foot_force: torch.Tensor, dt: float):
    """legged_gym's foot air-time bookkeeping: (air time this step, first contact, next air time, contact).

    A contact is a foot force above 1 N, filtered by an OR with the last step's (legged_gym's guard
    against flickering contacts), so a foot in the air for k steps lands with k * dt.
    """
    contact = foot_force > CONTACT_THRESHOLD
    filtered = contact | last_contact
    first = (air > 0) & filtered
    now = air + dt
    return now, first, now * ~filtered, contact


def tracking_lin_vel_x(s: TaskState, p: TermParams) -> torch.Tensor:
    """exp(-(command - v_x)^2 / sigma): 1 at perfect forward-velocity tracking."""
    return torch.exp(-(s.command - s.base_lin_vel[:, 0]).square() / p.tracking_sigma)


def lin_vel_z(s: TaskState, p: TermParams) -> torch.Tensor:
    """Squared vertical base velocity."""
    return s.base_lin_vel[:, 2].square()


def ang_vel_xy(s: TaskState, p: TermParams) -> torch.Tensor:
    """Squared roll and pitch rates."""
    return s.base_ang_vel[:, :2].square().sum(-1)


def ang_vel_z(s: TaskState, p: TermParams) -> torch.Tensor:
    """Squared yaw rate (the command asks for none)."""
    return s.base_ang_vel[:, 2].square()


def base_height(s: TaskState, p: TermParams) -> torch.Tensor:
    """Squared error of the base height to its target."""
    return (s.base_height - p.base_height_target).square()


def collision(s: TaskState, p: TermParams) -> torch.Tensor:
    """Number of thighs and calves touching the ground."""
    return (s.collision_force > CONTACT_THRESHOLD).float().sum(-1)


def feet_contact_forces(s: TaskState, p: TermParams) -> torch.Tensor:
    """Sum of foot contact forces above the limit (N)."""
    return (s.foot_force - p.contact_force_limit).clamp_min(0).sum(-1)


def dof_acc(s: TaskState, p: TermParams) -> torch.Tensor:
    """Sum of squared joint accelerations."""
    return s.joint_acc.square().sum(-1)


def dof_pos_limits(s: TaskState, p: TermParams) -> torch.Tensor:
    """Sum of how far joints are beyond their soft limits (rad)."""
    below = (p.soft_lower - s.joint_pos).clamp_min(0)
    above = (s.joint_pos - p.soft_upper).clamp_min(0)
    return (below + above).sum(-1)


def torques(s: TaskState, p: TermParams) -> torch.Tensor:
    """Sum of squared actuator torques."""
    return s.torques.square().sum(-1)


def feet_air_time(s: TaskState, p: TermParams) -> torch.Tensor:
    """Sum over feet landing this step of (air time - 0.5 s); 0 when the command's norm is <= 0.1 m/s."""
    landed = ((s.foot_air_time - 0.5) * s.foot_first_contact).sum(-1)
    return landed * (s.command.abs() > 0.1)


TERMS = {
    f.__name__: f
    for f in (
        tracking_lin_vel_x,
        lin_vel_z,
        ang_vel_xy,
        ang_vel_z,
        base_height,
        collision,
        feet_contact_forces,
        dof_acc,
        dof_pos_limits,
        torques,
        feet_air_time,
    )
}


def compute_terms(
    s: TaskState,
    p: TermParams,
    scales: dict[str, float],
    dt: float,
    known: dict[str, torch.Tensor] | None = None,
) -> dict[str, torch.Tensor]:
    """Every term multiplied by its scale and dt (terms with scale 0 are skipped).

    ``known``: unscaled terms the caller has already computed with these functions (the env's
    tracking ratio is the tracking term), used instead of computing them again.
    """
    known = known or {}
    return {
        name: known[name] * (scales[name] * dt) if name in known else fn(s, p) * (scales[name] * dt)
        for name, fn in TERMS.items()
        if scales[name] != 0
    }

"""Gait analysis: stance detection, cycles cut at front-left touchdowns, contact patterns, ROM, DTW."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from ampbench.envs.go2 import robot
from ampbench.core.errors import UserError

LEFT_JOINTS = tuple(i for i, n in enumerate(robot.JOINT_NAMES) if n[1] == "L")  # FL_*, RL_*
FL_JOINTS = (0, 1, 2)


def stance_from_force(force: np.ndarray, threshold: float = 1.0) -> np.ndarray:
    """Rollout stance [T,4]: a foot is on the ground while its contact force exceeds threshold (N)."""
    return np.asarray(force, dtype=float) > threshold


def foot_height(root_pos: np.ndarray, root_quat: np.ndarray, foot_base: np.ndarray) -> np.ndarray:
    """Height of each foot sphere's lowest point above z=0 [T,4] from base-frame foot centres."""
    rot = Rotation.from_quat(np.asarray(root_quat)[:, [1, 2, 3, 0]])  # wxyz -> scipy's xyzw
    world = np.einsum("tij,tkj->tki", rot.as_matrix(), foot_base) + root_pos[:, None, :]
    return world[..., 2] - robot.FOOT_RADIUS


def stance_from_height(height: np.ndarray, threshold: float = 0.02) -> np.ndarray:
    """Reference stance [T,4]: a foot is on the ground while its height is under threshold (m)."""
    return np.asarray(height, dtype=float) < threshold


def touchdowns(stance_foot: np.ndarray) -> np.ndarray:
    """Frames where one foot goes from swing to stance."""
    s = np.asarray(stance_foot, dtype=bool)
    return np.flatnonzero(s[1:] & ~s[:-1]) + 1


def gait_cycles(
    stance: np.ndarray,
    dt: float,
    start: int = 0,
    stop: int | None = None,
    min_time: float = 0.0,
    max_time: float = np.inf,
) -> list[tuple[int, int]]:
    """Cycles [a, b) between consecutive front-left touchdowns inside frames [start, stop)."""
    stop = len(stance) if stop is None else stop
    td = touchdowns(stance[:, 0])
    td = td[(td >= start) & (td < stop)]
    return [(int(a), int(b)) for a, b in zip(td[:-1], td[1:]) if min_time <= (b - a) * dt <= max_time]


def resample_cycle(signal: np.ndarray, a: int, b: int, points: int = 101) -> np.ndarray:
    """Signal [T, ...] over one cycle, linear in time from frame a (0 %) to frame b (100 %)."""
    t = np.linspace(a, b, points)
    flat = signal.reshape(len(signal), -1)
    out = np.stack([np.interp(t, np.arange(len(signal)), flat[:, j]) for j in range(flat.shape[1])], -1)
    return out.reshape((points,) + signal.shape[1:])


def contact_phase(stance: np.ndarray, a: int, b: int, points: int = 101) -> np.ndarray:
    """Stance [points, 4] over one cycle: the state of the frame each phase point falls in."""
    # Phase points at 0..100 % like resample_cycle; 100 % is the next touchdown, so it reads frame b-1.
    idx = np.minimum(a + np.floor(np.linspace(0.0, 1.0, points) * (b - a) + 1e-9).astype(int), b - 1)
    return stance[idx]


def range_of_motion(
    joint_pos: np.ndarray, cycles: list[tuple[int, int]], joints: tuple[int, ...] = LEFT_JOINTS
) -> np.ndarray:
    """Per cycle and joint: max - min of the angle over the cycle's frames [a, b) -> [C, J]."""
    return np.array([[np.ptp(joint_pos[a:b, j]) for j in joints] for a, b in cycles]).reshape(-1, len(joints))


def dtw(x: np.ndarray, y: np.ndarray) -> tuple[float, int]:
    """Dynamic time warping with Euclidean frame cost: (total cost of the best path, its length)."""
    x = np.asarray(x, float).reshape(len(x), -1)
    y = np.asarray(y, float).reshape(len(y), -1)
    cost = np.linalg.norm(x[:, None, :] - y[None, :, :], axis=-1)
    n, m = cost.shape
    acc = np.full((n + 1, m + 1), np.inf)
    acc[0, 0] = 0.0
    for i in range(1, n + 1):
        for j in range(1, m + 1):
            acc[i, j] = cost[i - 1, j - 1] + min(acc[i - 1, j - 1], acc[i - 1, j], acc[i, j - 1])
    # Walk back along the optimal path to count its steps (the mean cost per step is in radians).
    i, j, length = n, m, 1
    while (i, j) != (1, 1):
        moves = [(acc[i - 1, j - 1], i - 1, j - 1), (acc[i - 1, j], i - 1, j), (acc[i, j - 1], i, j - 1)]
        _, i, j = min(moves, key=lambda t: t[0])
        length += 1
    return float(acc[n, m]), length


def command_segments(command: np.ndarray, dt: float, settle: float = 0.0) -> list[tuple[int, int, float]]:
    """Plateaus of a constant command as (first frame after `settle` s, end frame, command)."""
    command = np.asarray(command, float)
    if command.size == 0:
        return []
    edges = np.flatnonzero(np.abs(np.diff(command)) > 1e-6) + 1
    bounds = np.r_[0, edges, len(command)]
    skip = int(round(settle / dt))
    out = []
    for a, b in zip(bounds[:-1], bounds[1:]):
        # The first segment starts from a reset, every later one from a command change: both settle.
        if b - a > 1 and a + skip < b:
            out.append((int(a + skip), int(b), float(command[a])))
    return out


@dataclass
class GaitSegment:
    """One stretch of gait: joint angles, stance and its cycles (rollout or reference)."""

    label: str
    dt: float
    joint_pos: np.ndarray  # [T, 12]
    stance: np.ndarray  # [T, 4] bool
    cycles: list[tuple[int, int]]
    command: float = float("nan")


@dataclass
class GaitStats:
    """Cycle statistics of one gait, pooled over segments (seeds)."""

    label: str
    n_cycles: int
    cycle_time: tuple[float, float]  # mean, std (s)
    contact: np.ndarray  # [P, 4] share of cycles in stance at each phase point
    duty: np.ndarray  # [4] mean stance share of a cycle per foot
    fl_mean: np.ndarray  # [P, 3] FL hip/thigh/calf over the cycle
    fl_std: np.ndarray  # [P, 3]
    rom_mean: np.ndarray  # [6] left-side joints
    rom_std: np.ndarray  # [6] population std over cycles


def summarise(label: str, segments: list[GaitSegment], points: int = 101) -> GaitStats:
    """Pool the cycles of all segments into contact, joint-angle, duty-factor and ROM statistics."""
    contacts, fl, roms, times, duty = [], [], [], [], []
    for seg in segments:
        for a, b in seg.cycles:
            contacts.append(contact_phase(seg.stance, a, b, points))
            fl.append(resample_cycle(seg.joint_pos[:, FL_JOINTS], a, b, points))
            duty.append(seg.stance[a:b].mean(axis=0))
            times.append((b - a) * seg.dt)
        roms.append(range_of_motion(seg.joint_pos, seg.cycles))
    if not times:
        raise UserError(f"gait {label!r}: no complete gait cycle (front-left touchdown to touchdown)")
    fl_arr, rom = np.stack(fl), np.concatenate(roms)
    return GaitStats(
        label,
        len(times),
        (float(np.mean(times)), float(np.std(times))),
        np.mean(contacts, axis=0),
        np.mean(duty, axis=0),
        fl_arr.mean(0),
        fl_arr.std(0),
        rom.mean(0),
        rom.std(0),
    )


def dtw_to_reference(
    segment: GaitSegment, reference: GaitSegment, joints: tuple[int, ...] = tuple(range(12))
) -> list[float]:
    """Per cycle of the segment: DTW cost to the reference cycle per warping step (rad)."""
    if not reference.cycles or not segment.cycles:
        return []
    ra, rb = reference.cycles[0]
    # Resample the reference cycle at the rollout's rate so warping compares equal time steps.
    n_ref = max(2, int(round((rb - ra) * reference.dt / segment.dt)) + 1)
    ref = resample_cycle(reference.joint_pos[:, joints], ra, rb, n_ref)
    costs = []
    for a, b in segment.cycles:
        total, length = dtw(segment.joint_pos[a : b + 1, joints], ref)
        costs.append(total / length)
    return costs

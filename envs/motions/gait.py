"""Synthetic dog gaits at German-Shepherd scale, as keypoint clips of one gait cycle.

The real mocap of the paper cannot be downloaded here, so the shipped clips come from this
generator and then go through the same retargeting as real mocap. Each paw is planted in the
world during stance and moves forward on a cycloid during swing (zero horizontal velocity at
lift-off and touch-down) while lifting on a half sine; the trunk moves at constant speed with a
small bob, pitch and roll.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from ampbench.envs.motions.clip import KeypointClip

# Footfall (touch-down) phases per leg, in the order FL FR RL RR (= LF RF LH RH).
WALK_FOOTFALLS = [0.25, 0.75, 0.0, 0.5]  # lateral sequence LH, LF, RH, RF a quarter apart
TROT_FOOTFALLS = [0.0, 0.5, 0.5, 0.0]  # diagonal pairs LF+RH, RF+LH half a cycle apart


@dataclass
class GaitConfig:
    """One gait cycle of a dog (metres, seconds, radians)."""

    name: str = "walk"
    frames: int = 55
    frame_time: float = 0.021
    duty_factor: float = 0.65  # share of the cycle a paw is on the ground
    stride_length: float = 0.85  # body travel per cycle (m)
    swing_height: float = 0.08  # peak paw lift (m)
    footfalls: list[float] = field(default_factory=lambda: list(WALK_FOOTFALLS))
    shoulder_height: float = 0.46  # shoulder joint above the ground
    hip_height: float = 0.48  # hip joint above the ground
    body_length: float = 0.50  # shoulder joint to hip joint
    limb_spacing: float = 0.16  # lateral distance between left and right limbs
    front_limb: list[float] = field(default_factory=lambda: [0.28, 0.28])  # upper, lower length
    hind_limb: list[float] = field(default_factory=lambda: [0.29, 0.29])
    bob_amplitude: float = 0.01  # vertical trunk oscillation, twice per cycle
    pitch_amplitude: float = 0.02  # twice per cycle
    roll_amplitude: float = 0.02  # once per cycle (weight shift side to side)

    def validate(self) -> None:
        """Raise ValueError naming the first bad parameter."""
        where = f"gait {self.name!r}"
        if self.frames < 3:
            raise ValueError(f"{where}: frames must be >= 3, got {self.frames}")
        if self.frame_time <= 0:
            raise ValueError(f"{where}: frame_time must be > 0, got {self.frame_time}")
        if not 0.0 < self.duty_factor < 1.0:
            raise ValueError(f"{where}: duty_factor must be in (0, 1), got {self.duty_factor}")
        if len(self.footfalls) != 4:
            raise ValueError(f"{where}: footfalls needs 4 phases (FL FR RL RR), got {self.footfalls}")
        if self.stride_length < 0 or self.swing_height < 0:
            raise ValueError(f"{where}: stride_length and swing_height must be >= 0")


def walk_config() -> GaitConfig:
    """The shipped walk: 55 frames (1.134 s), four-beat lateral sequence."""
    return GaitConfig()


def trot_config() -> GaitConfig:
    """The shipped trot: 40 frames (0.819 s), diagonal pairs."""
    return GaitConfig(
        name="trot",
        frames=40,
        duty_factor=0.45,
        stride_length=1.1,
        swing_height=0.10,
        footfalls=list(TROT_FOOTFALLS),
        bob_amplitude=0.015,
        pitch_amplitude=0.03,
        roll_amplitude=0.015,
    )


GAITS = {"walk": walk_config, "trot": trot_config}


def stance_mask(cfg: GaitConfig) -> np.ndarray:
    """[T, 4] bool: paw on the ground (by construction) at each frame."""
    phase = np.arange(cfg.frames) / (cfg.frames - 1)
    u = (phase[:, None] - np.asarray(cfg.footfalls)[None]) % 1.0
    return u < cfg.duty_factor


def _hip_offsets(cfg: GaitConfig) -> np.ndarray:
    """Shoulder/hip joints in the root frame [4, 3]; the root sits midway between them."""
    root_h = 0.5 * (cfg.shoulder_height + cfg.hip_height)
    x = np.array([1, 1, -1, -1]) * 0.5 * cfg.body_length
    y = np.array([1, -1, 1, -1]) * 0.5 * cfg.limb_spacing
    z = np.array([cfg.shoulder_height] * 2 + [cfg.hip_height] * 2) - root_h
    return np.stack((x, y, z), -1)


def _root_motion(cfg: GaitConfig, t: np.ndarray, period: float) -> tuple[np.ndarray, np.ndarray]:
    """Root positions [T, 3] and wxyz orientations [T, 4]."""
    speed = cfg.stride_length / period
    w = 2 * np.pi / period
    root_h = 0.5 * (cfg.shoulder_height + cfg.hip_height)
    pos = np.stack((speed * t, np.zeros_like(t), root_h + cfg.bob_amplitude * np.cos(2 * w * t)), -1)
    euler = np.stack(
        (cfg.roll_amplitude * np.sin(w * t), cfg.pitch_amplitude * np.sin(2 * w * t), np.zeros_like(t)), -1
    )
    quat = Rotation.from_euler("xyz", euler).as_quat(scalar_first=True)
    return pos, quat


def _paws(cfg: GaitConfig, t: np.ndarray, period: float, hips0: np.ndarray) -> np.ndarray:
    """World paw positions [T, 4, 3]: planted in stance, cycloid arcs in swing."""
    speed = cfg.stride_length / period
    beta = cfg.duty_factor
    u = (t[:, None] / period - np.asarray(cfg.footfalls)[None]) % 1.0
    stance = u < beta
    # mid-stance of the current stance (or of the one just left in swing): paw under the hip
    t_mid = t[:, None] - (u - 0.5 * beta) * period
    x_planted = speed * t_mid + hips0[None, :, 0]
    s = np.clip((u - beta) / (1.0 - beta), 0.0, 1.0)
    x = np.where(stance, x_planted, x_planted + cfg.stride_length * (s - np.sin(2 * np.pi * s) / (2 * np.pi)))
    z = np.where(stance, 0.0, cfg.swing_height * np.sin(np.pi * s))
    y = np.broadcast_to(hips0[None, :, 1], x.shape)
    return np.stack((x, y, z), -1)


def _knees(
    hips: np.ndarray, paws: np.ndarray, limbs: np.ndarray, bend: np.ndarray, R: Rotation
) -> np.ndarray:
    """Knee/elbow positions [T, 4, 3] by two-link geometry in each limb's sagittal plane."""
    inv = R.inv()
    knees = np.empty_like(hips)
    for leg in range(4):
        v = inv.apply(paws[:, leg] - hips[:, leg])  # root frame
        dist = np.linalg.norm(v[:, [0, 2]], axis=-1)
        l1, l2 = limbs[leg]
        dist_c = np.clip(dist, 1e-6, l1 + l2 - 1e-6)
        a = np.arccos(np.clip((l1**2 + dist_c**2 - l2**2) / (2 * l1 * dist_c), -1.0, 1.0))
        ang = np.arctan2(v[:, 2], v[:, 0]) + bend[leg] * a  # rotate the hip->paw line by a
        k = np.stack((l1 * np.cos(ang), 0.5 * v[:, 1], l1 * np.sin(ang)), -1)
        knees[:, leg] = hips[:, leg] + R.apply(k)
    return knees


def generate(cfg: GaitConfig) -> KeypointClip:
    """Keypoint clip of one cycle: frame frames-1 repeats frame 0's pose one stride later."""
    cfg.validate()
    period = (cfg.frames - 1) * cfg.frame_time
    t = np.arange(cfg.frames) * cfg.frame_time
    root_pos, root_quat = _root_motion(cfg, t, period)
    R = Rotation.from_quat(root_quat, scalar_first=True)
    offsets = _hip_offsets(cfg)
    hips = root_pos[:, None, :] + np.stack([R.apply(offsets[leg]) for leg in range(4)], axis=1)
    paws = _paws(cfg, t, period, offsets)  # root starts at x = y = 0, heading +x
    limbs = np.array([cfg.front_limb] * 2 + [cfg.hind_limb] * 2, dtype=np.float64)
    # elbows point back (knee behind the hip-paw line), stifles forward
    bend = np.array([-1.0, -1.0, 1.0, 1.0])
    knees = _knees(hips, paws, limbs, bend, R)
    keypoints = np.stack((hips, knees, paws), axis=2)
    return KeypointClip(
        fps=1.0 / cfg.frame_time,
        root_pos=root_pos,
        root_quat=root_quat,
        keypoints=keypoints,
        loop=True,
        source=f"gait:{cfg.name}",
    )

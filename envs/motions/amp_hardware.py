"""Motion files in the AMP_for_hardware format (JSON): reading into and writing from MotionClip.

The format (Escontrela et al.'s AMP_for_hardware, used by the paper author's public code):

    {"LoopMode": "Wrap" | "Clamp", "FrameDuration": s, "EnableCycleOffsetPosition": bool,
     "EnableCycleOffsetRotation": bool, "MotionWeight": w, "Frames": [[61 numbers], ...]}

Columns of a frame (``COLUMNS``): root position (world), root quaternion **x y z w** (world),
joint angles (FL FR RL RR x hip thigh calf), toe positions relative to the base (base frame),
base linear and angular velocity (base frame), joint velocities, toe velocities (base frame).
ampbench keeps quaternions as w x y z (MuJoCo); the conversion happens only here.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ampbench.envs.go2 import robot
from ampbench.envs.motions.clip import MIN_FRAMES, MotionClip
from ampbench.envs.motions.kinematics import LOWER, UPPER, forward_kinematics
from ampbench.envs.motions.retarget import RetargetConfig, foot_world

# (name, width) in file order; 61 numbers in all.
COLUMNS = (
    ("root_pos", 3),
    ("root_quat_xyzw", 4),
    ("joint_pos", 12),
    ("toe_pos", 12),
    ("base_lin_vel", 3),
    ("base_ang_vel", 3),
    ("joint_vel", 12),
    ("toe_vel", 12),
)
NUM_COLUMNS = sum(w for _, w in COLUMNS)
LOOP_MODES = {"Wrap": True, "Clamp": False}
SUFFIXES = (".json", ".txt")  # the author's repository names its JSON motion files *.txt
TOE_TOLERANCE = 0.01  # m: above this the file's toes are not where the Go2's feet would be


def _slices() -> dict[str, slice]:
    out, start = {}, 0
    for name, width in COLUMNS:
        out[name] = slice(start, start + width)
        start += width
    return out


SLICES = _slices()


@dataclass
class ToeCheck:
    """Toe positions of the file against ampbench's Go2 forward kinematics of its joint angles."""

    max_error: float  # m, largest distance over frames and feet
    frame: int
    leg: str
    out_of_range: int  # leg-frames with a joint angle outside the Go2's joint ranges

    @property
    def ok(self) -> bool:
        return self.max_error <= TOE_TOLERANCE

    def summary(self) -> str:
        return (
            f"toe check against ampbench's Go2 model: largest difference {self.max_error * 1000:.1f} mm "
            f"(frame {self.frame}, {self.leg}); {self.out_of_range} leg-frames outside the Go2's joint ranges"
        )

    def warning(self, source: str) -> str:
        return (
            f"{source}: toe positions differ from ampbench's Go2 forward kinematics "
            f"of the file's joint angles "
            f"by up to {self.max_error * 100:.1f} cm (frame {self.frame}, {self.leg}; warning above "
            f"{TOE_TOLERANCE * 100:.0f} cm): the clip is probably of another robot (e.g. A1) or another "
            f"joint convention, and the Go2 will not match it"
        )


def outside_joint_ranges(joint_pos: np.ndarray) -> np.ndarray:
    """[T, 4] bool: the leg has a joint angle outside the Go2's range in that frame."""
    q = joint_pos.reshape(-1, 4, 3)
    return ((q < LOWER - 1e-9) | (q > UPPER + 1e-9)).any(-1)


def toe_check(clip: MotionClip) -> ToeCheck:
    """Compare a clip's stored foot positions with forward kinematics of its joint angles."""
    err = np.linalg.norm(
        forward_kinematics(clip.joint_pos.reshape(-1, 4, 3)) - clip.foot_pos, axis=-1
    )  # [T, 4]
    frame, leg = np.unravel_index(int(np.argmax(err)), err.shape)
    outside = outside_joint_ranges(clip.joint_pos)
    return ToeCheck(float(err[frame, leg]), int(frame), robot.LEGS[leg], int(outside.sum()))


def _read_json(path: Path) -> dict:
    if not path.is_file():
        raise ValueError(f"{path}: no such motion file")
    try:
        data = json.loads(path.read_text())
    except UnicodeDecodeError:
        raise ValueError(f"{path}: not a JSON motion file (not text)") from None
    except json.JSONDecodeError as exc:
        where = f"line {exc.lineno} column {exc.colno}"
        raise ValueError(f"{path}: not a JSON motion file ({exc.msg} at {where})") from None
    if not isinstance(data, dict):
        raise ValueError(
            f"{path}: not an AMP_for_hardware motion file (top level is a {type(data).__name__}, "
            f"expected an object with LoopMode, FrameDuration, Frames)"
        )
    return data


def _number(path: Path, data: dict, key: str, default=None) -> float:
    if key not in data:
        if default is None:
            raise ValueError(f"{path}: missing key {key!r}")
        return default
    value = data[key]
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(f"{path}: {key} must be a finite number, got {value!r}")
    return float(value)


def _flag(path: Path, data: dict, key: str) -> bool:
    value = data.get(key, False)  # absent = off, as in the format's original loader
    if not isinstance(value, bool):
        raise ValueError(f"{path}: {key} must be true or false, got {value!r}")
    return value


def _frames(path: Path, data: dict) -> np.ndarray:
    rows = data.get("Frames")
    if rows is None:
        raise ValueError(f"{path}: missing key 'Frames'")
    if not isinstance(rows, list):
        raise ValueError(f"{path}: Frames must be a list of rows, got {type(rows).__name__}")
    for i, row in enumerate(rows):
        if not isinstance(row, list):
            raise ValueError(
                f"{path}: frame {i} is a {type(row).__name__}, expected a list of {NUM_COLUMNS} numbers"
            )
        if len(row) != NUM_COLUMNS:
            raise ValueError(
                f"{path}: frame {i} has {len(row)} numbers, expected {NUM_COLUMNS} "
                f"(root pos 3, quat xyzw 4, joints 12, toes 12, lin vel 3, ang vel 3, "
                f"joint vel 12, toe vel 12)"
            )
        bad = [j for j, v in enumerate(row) if isinstance(v, bool) or not isinstance(v, (int, float))]
        if bad:
            raise ValueError(f"{path}: frame {i} column {bad[0]} is {row[bad[0]]!r}, not a number")
    if len(rows) < MIN_FRAMES:
        raise ValueError(f"{path}: {len(rows)} frames, at least {MIN_FRAMES} needed")
    x = np.asarray(rows, dtype=np.float64)
    nonfinite = np.argwhere(~np.isfinite(x))
    if len(nonfinite):
        i, j = nonfinite[0]
        raise ValueError(f"{path}: NaN/inf in frame {i} column {j}")
    return x


def read_amp_hardware(path: str | Path, name: str | None = None) -> tuple[MotionClip, ToeCheck]:
    """Go2 motion clip of an AMP_for_hardware JSON file, and its toe check."""
    path = Path(path)
    data = _read_json(path)
    mode = data.get("LoopMode")
    if mode is None:
        raise ValueError(f"{path}: missing key 'LoopMode'")
    if not isinstance(mode, str) or mode not in LOOP_MODES:
        raise ValueError(f"{path}: unknown LoopMode {mode!r} (expected one of {sorted(LOOP_MODES)})")
    frame_duration = _number(path, data, "FrameDuration")
    if frame_duration <= 0:
        raise ValueError(f"{path}: FrameDuration must be positive, got {frame_duration}")
    weight = _number(path, data, "MotionWeight", default=1.0)
    if weight < 0:
        raise ValueError(f"{path}: MotionWeight must be >= 0, got {weight}")
    x = _frames(path, data)
    s = SLICES
    T = len(x)
    root_pos = x[:, s["root_pos"]]
    root_quat = np.roll(x[:, s["root_quat_xyzw"]], 1, axis=1)  # x y z w -> w x y z
    foot_pos = x[:, s["toe_pos"]].reshape(T, 4, 3)
    joint_pos = x[:, s["joint_pos"]]
    norm = np.linalg.norm(root_quat, axis=1, keepdims=True)
    if (norm < 1e-6).any():
        raise ValueError(f"{path}: zero root quaternion in frame {int(np.argmax(norm[:, 0] < 1e-6))}")
    root_quat = root_quat / norm
    # contacts are not in the format: the same rule as retargeting (foot centre near the ground)
    feet = foot_world(root_pos, root_quat, foot_pos)
    clip = MotionClip(
        name=name or path.stem,
        fps=1.0 / frame_duration,
        loop=LOOP_MODES[mode],
        root_pos=root_pos,
        root_quat=root_quat,
        joint_pos=joint_pos,
        joint_vel=x[:, s["joint_vel"]],
        foot_pos=foot_pos,
        base_lin_vel=x[:, s["base_lin_vel"]],
        base_ang_vel=x[:, s["base_ang_vel"]],
        foot_contact=feet[..., 2] - robot.FOOT_RADIUS < RetargetConfig().contact_height,
        ik_clamped=outside_joint_ranges(joint_pos),
        weight=weight,
        cycle_offset_pos=_flag(path, data, "EnableCycleOffsetPosition"),
        cycle_offset_rot=_flag(path, data, "EnableCycleOffsetRotation"),
        source=str(path),
    )
    return clip, toe_check(clip)


def toe_velocities(clip: MotionClip) -> np.ndarray:
    """[T, 4, 3] forward differences of the base-frame foot positions (the format's convention)."""
    f = clip.foot_pos
    v = np.empty_like(f)
    v[:-1] = (f[1:] - f[:-1]) * clip.fps
    # a looping clip's last frame is its first again, so it continues like frame 0
    v[-1] = v[0] if clip.loop else v[-2]
    return v


def write_amp_hardware(clip: MotionClip, path: str | Path) -> Path:
    """Write a clip as an AMP_for_hardware JSON file (full float precision, one frame per line)."""
    path = Path(path)
    T = clip.num_frames
    cols = {
        "root_pos": clip.root_pos,
        "root_quat_xyzw": np.roll(clip.root_quat, -1, axis=1),
        "joint_pos": clip.joint_pos,
        "toe_pos": clip.foot_pos.reshape(T, 12),
        "base_lin_vel": clip.base_lin_vel,
        "base_ang_vel": clip.base_ang_vel,
        "joint_vel": clip.joint_vel,
        "toe_vel": toe_velocities(clip).reshape(T, 12),
    }
    frames = np.concatenate([cols[name] for name, _ in COLUMNS], axis=1)
    header = {
        "LoopMode": "Wrap" if clip.loop else "Clamp",
        "FrameDuration": clip.dt,
        "EnableCycleOffsetPosition": bool(clip.cycle_offset_pos),
        "EnableCycleOffsetRotation": bool(clip.cycle_offset_rot),
        "MotionWeight": float(clip.weight),
    }
    lines = [f"  {json.dumps(k)}: {json.dumps(v)}," for k, v in header.items()]
    rows = ",\n".join("    " + json.dumps([float(v) for v in row]) for row in frames)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("{\n" + "\n".join(lines) + '\n  "Frames": [\n' + rows + "\n  ]\n}\n")
    return path

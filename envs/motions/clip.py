"""In-memory clips and their ``.npz`` files: keypoint clips (mocap side) and Go2 motion clips.

Keypoint clip file (``.npz``, world frame, metres, x forward, y left, z up):
``fps`` scalar; ``root_pos [T,3]``; ``root_quat [T,4]`` (w, x, y, z); ``keypoints [T,4,3,3]``
= leg (LF, RF, LH, RH, i.e. FL FR RL RR) x point (hip/shoulder, knee/elbow, paw) x xyz;
optional ``loop`` (bool: the last frame repeats the first pose one cycle later).
"""

from __future__ import annotations

import io
import zipfile
from dataclasses import dataclass, field, fields
from typing import ClassVar
from pathlib import Path

import numpy as np

MIN_FRAMES = 3  # central differences need a neighbour on each side
KEYPOINT_NAMES = ("hip", "knee", "paw")
# A fixed timestamp makes the zip bytes depend on the arrays only (np.savez stamps "now").
_ZIP_DATE = (1980, 1, 1, 0, 0, 0)


def write_npz(path: str | Path, arrays: dict[str, np.ndarray]) -> None:
    """Write arrays as an uncompressed ``.npz`` whose bytes depend only on the arrays."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_STORED) as zf:
        for name in sorted(arrays):
            buf = io.BytesIO()
            np.lib.format.write_array(buf, np.asarray(arrays[name]), allow_pickle=False)
            info = zipfile.ZipInfo(f"{name}.npy", date_time=_ZIP_DATE)
            info.external_attr = 0o644 << 16
            zf.writestr(info, buf.getvalue())


def read_npz(path: str | Path, required: tuple[str, ...]) -> dict[str, np.ndarray]:
    """Read an ``.npz`` and check that the required keys are present."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"{path}: no such clip file")
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
    except (OSError, ValueError, zipfile.BadZipFile) as exc:
        raise ValueError(f"{path}: not a readable .npz file ({exc})") from None
    missing = [k for k in required if k not in arrays]
    if missing:
        raise ValueError(f"{path}: missing arrays {missing}")
    return arrays


def _check_array(source: str, name: str, x: np.ndarray, shape_tail: tuple[int, ...]) -> np.ndarray:
    """Float64 copy of x after checking its trailing shape, frame count and finiteness."""
    x = np.asarray(x, dtype=np.float64)
    if x.ndim != 1 + len(shape_tail) or x.shape[1:] != shape_tail:
        raise ValueError(
            f"{source}: {name} has shape {x.shape}, expected [T, {', '.join(map(str, shape_tail))}]"
        )
    if x.shape[0] < MIN_FRAMES:
        raise ValueError(f"{source}: {name} has {x.shape[0]} frames, at least {MIN_FRAMES} needed")
    bad = ~np.isfinite(x)
    if bad.any():
        frame = int(np.argwhere(bad)[0][0])
        raise ValueError(f"{source}: {name} has NaN/inf values (first at frame {frame})")
    return x


def _check_fps(source: str, fps) -> float:
    fps = float(np.asarray(fps))
    if not np.isfinite(fps) or fps <= 0:
        raise ValueError(f"{source}: fps must be a positive number, got {fps}")
    return fps


def _check_quat(source: str, q: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(q, axis=-1)
    if (n < 1e-6).any():
        raise ValueError(f"{source}: root_quat has a zero quaternion at frame {int(np.argmax(n < 1e-6))}")
    return q / n[:, None]


@dataclass
class KeypointClip:
    """Mocap-side clip: root pose and 3-D leg keypoints per frame (world frame)."""

    fps: float
    root_pos: np.ndarray  # [T, 3]
    root_quat: np.ndarray  # [T, 4] wxyz
    keypoints: np.ndarray  # [T, 4, 3, 3] leg x (hip, knee, paw) x xyz
    loop: bool = False
    source: str = "<memory>"

    def __post_init__(self):
        self.fps = _check_fps(self.source, self.fps)
        self.root_pos = _check_array(self.source, "root_pos", self.root_pos, (3,))
        self.root_quat = _check_quat(
            self.source, _check_array(self.source, "root_quat", self.root_quat, (4,))
        )
        self.keypoints = _check_array(self.source, "keypoints", self.keypoints, (4, 3, 3))
        n = {len(self.root_pos), len(self.root_quat), len(self.keypoints)}
        if len(n) != 1:
            raise ValueError(
                f"{self.source}: root_pos, root_quat and keypoints have different frame counts {sorted(n)}"
            )
        self.loop = bool(self.loop)

    @property
    def num_frames(self) -> int:
        return len(self.root_pos)

    def save(self, path: str | Path) -> None:
        write_npz(
            path,
            {
                "fps": np.float64(self.fps),
                "root_pos": self.root_pos,
                "root_quat": self.root_quat,
                "keypoints": self.keypoints,
                "loop": np.bool_(self.loop),
            },
        )

    @classmethod
    def load(cls, path: str | Path) -> "KeypointClip":
        a = read_npz(path, ("fps", "root_pos", "root_quat", "keypoints"))
        return cls(
            fps=a["fps"],
            root_pos=a["root_pos"],
            root_quat=a["root_quat"],
            keypoints=a["keypoints"],
            loop=bool(a.get("loop", False)),
            source=str(path),
        )


@dataclass
class MotionClip:
    """Go2 motion clip: the retargeted reference (base frame quantities as in ``AMP_LAYOUT``)."""

    name: str
    fps: float
    loop: bool
    root_pos: np.ndarray  # [T, 3] world
    root_quat: np.ndarray  # [T, 4] wxyz world
    joint_pos: np.ndarray  # [T, 12] actuator order
    joint_vel: np.ndarray  # [T, 12]
    foot_pos: np.ndarray  # [T, 4, 3] foot centres relative to the base, base frame
    base_lin_vel: np.ndarray  # [T, 3] base frame
    base_ang_vel: np.ndarray  # [T, 3] base frame
    foot_contact: np.ndarray  # [T, 4] bool (foot centre within contact height of the ground)
    ik_clamped: np.ndarray = field(default_factory=lambda: np.zeros((0, 4), bool))  # [T, 4] bool
    weight: float = 1.0  # sampling weight when the library is given no weights (MotionWeight)
    cycle_offset_pos: bool = True  # looping: the root's horizontal travel accumulates over cycles
    cycle_offset_rot: bool = False  # looping: the heading change over a cycle accumulates too
    source: str = "<memory>"

    ARRAYS: ClassVar[tuple[str, ...]] = (
        "root_pos",
        "root_quat",
        "joint_pos",
        "joint_vel",
        "foot_pos",
        "base_lin_vel",
        "base_ang_vel",
        "foot_contact",
        "ik_clamped",
    )
    # Scalars written only when they differ from these defaults, so files of clips that never
    # set them (the shipped ones) keep their bytes.
    OPTIONAL: ClassVar[dict[str, object]] = {
        "weight": 1.0,
        "cycle_offset_pos": True,
        "cycle_offset_rot": False,
    }

    def __post_init__(self):
        self.fps = _check_fps(self.source, self.fps)
        shapes = {
            "root_pos": (3,),
            "root_quat": (4,),
            "joint_pos": (12,),
            "joint_vel": (12,),
            "foot_pos": (4, 3),
            "base_lin_vel": (3,),
            "base_ang_vel": (3,),
        }
        for name, tail in shapes.items():
            setattr(self, name, _check_array(self.source, name, getattr(self, name), tail))
        self.root_quat = _check_quat(self.source, self.root_quat)
        self.foot_contact = np.asarray(self.foot_contact, dtype=bool)
        if self.ik_clamped.size == 0:
            self.ik_clamped = np.zeros((len(self.root_pos), 4), bool)
        self.ik_clamped = np.asarray(self.ik_clamped, dtype=bool)
        self.weight = float(self.weight)
        if not np.isfinite(self.weight) or self.weight < 0:
            raise ValueError(f"{self.source}: weight must be a number >= 0, got {self.weight}")
        self.cycle_offset_pos, self.cycle_offset_rot = (
            bool(self.cycle_offset_pos),
            bool(self.cycle_offset_rot),
        )
        counts = {name: len(getattr(self, name)) for name in self.ARRAYS}
        if len(set(counts.values())) != 1:
            raise ValueError(f"{self.source}: arrays have different frame counts {counts}")

    @property
    def num_frames(self) -> int:
        return len(self.root_pos)

    @property
    def dt(self) -> float:
        return 1.0 / self.fps

    @property
    def duration(self) -> float:
        """(frames - 1) x frame time: the time spanned from the first to the last frame."""
        return (self.num_frames - 1) * self.dt

    @property
    def period_frames(self) -> int:
        """Frames of one period: a looping clip's last frame repeats its first."""
        return self.num_frames - 1 if self.loop else self.num_frames

    @property
    def mean_forward_speed(self) -> float:
        """Mean forward (base x) velocity over the clip (m/s)."""
        return float(self.base_lin_vel[: self.period_frames, 0].mean())

    def save(self, path: str | Path) -> None:
        arrays = {name: getattr(self, name) for name in self.ARRAYS}
        arrays.update(
            name=np.str_(self.name),
            fps=np.float64(self.fps),
            loop=np.bool_(self.loop),
            mean_forward_speed=np.float64(self.mean_forward_speed),
        )
        for key, default in self.OPTIONAL.items():
            if getattr(self, key) != default:
                arrays[key] = np.asarray(getattr(self, key))
        write_npz(path, arrays)

    @classmethod
    def load(cls, path: str | Path) -> "MotionClip":
        skip = ("source", "ik_clamped", *cls.OPTIONAL)
        keys = tuple(f.name for f in fields(cls) if f.name not in skip)
        a = read_npz(path, keys)
        kwargs = {k: a[k] for k in keys}
        kwargs.update(
            name=str(a["name"]), loop=bool(a["loop"]), ik_clamped=a.get("ik_clamped", np.zeros((0, 4), bool))
        )
        kwargs.update({k: a[k].item() if k in a else default for k, default in cls.OPTIONAL.items()})
        return cls(**kwargs, source=str(path))

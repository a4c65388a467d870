"""BVH mocap of quadruped skeletons -> keypoint clip, with a joint-name mapping from config.

An ``End Site`` gets the name ``<parent joint>_end`` (BVH leaves it unnamed); paws are
often end sites. Rotation channels compose in the order listed (intrinsic), as BVH defines.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from ampbench.envs.go2 import robot
from ampbench.envs.motions.clip import KeypointClip
from ampbench.envs.motions.retarget import RetargetConfig

_AXES = {"x": 0, "y": 1, "z": 2}


@dataclass
class BVHMapping:
    """Which BVH joints are each leg's hip/shoulder, knee/elbow and paw; units and axes."""

    legs: dict[str, list[str]] = field(default_factory=dict)  # FL FR RL RR -> [hip, knee, paw]
    root: str = ""  # root joint (empty: the BVH's ROOT)
    unit_scale: float = 1.0  # BVH units -> metres (0.01 for cm)
    axes: list[str] = field(default_factory=lambda: ["z", "x", "y"])  # BVH axis of our forward, left, up
    retarget: RetargetConfig = field(default_factory=RetargetConfig)


def load_mapping(path: str | Path) -> BVHMapping:
    """Read a mapping yaml (keys of :class:`BVHMapping`); bad keys or types name the file."""
    from omegaconf import OmegaConf
    from omegaconf.errors import OmegaConfBaseException

    try:
        cfg = OmegaConf.merge(OmegaConf.structured(BVHMapping), OmegaConf.load(path))
        return OmegaConf.to_object(cfg)
    except (OSError, OmegaConfBaseException) as e:
        raise ValueError(f"{path}: bad BVH mapping ({str(e).splitlines()[0]})") from None


@dataclass
class _Joint:
    name: str
    parent: int
    offset: np.ndarray
    channels: list[str]


class _Tokens:
    """Whitespace tokens of a BVH file with line numbers for error messages."""

    def __init__(self, text: str, source: str):
        self.items = [(tok, n + 1) for n, line in enumerate(text.splitlines()) for tok in line.split()]
        self.i = 0
        self.source = source

    def next(self) -> str:
        if self.i >= len(self.items):
            raise ValueError(f"{self.source}: unexpected end of file")
        tok = self.items[self.i][0]
        self.i += 1
        return tok

    def expect(self, word: str) -> None:
        tok = self.next()
        if tok.upper() != word.upper():
            raise ValueError(
                f"{self.source}: line {self.items[self.i - 1][1]}: expected {word!r}, got {tok!r}"
            )

    def floats(self, n: int) -> np.ndarray:
        if self.i + n > len(self.items):
            raise ValueError(f"{self.source}: unexpected end of file (expected {n} more numbers)")
        toks = self.items[self.i : self.i + n]
        self.i += n
        try:
            return np.array([float(tok) for tok, _ in toks])
        except ValueError:
            bad = next((tok, line) for tok, line in toks if not _is_float(tok))
            raise ValueError(f"{self.source}: line {bad[1]}: expected a number, got {bad[0]!r}") from None


def _is_float(tok: str) -> bool:
    try:
        float(tok)
        return True
    except ValueError:
        return False


def _parse_joint(tk: _Tokens, name: str, parent: int, joints: list[_Joint]) -> None:
    """Parse one ``{ OFFSET CHANNELS children }`` block (recursively)."""
    tk.expect("{")
    tk.expect("OFFSET")
    offset = tk.floats(3)
    idx = len(joints)
    joints.append(_Joint(name, parent, offset, []))
    while True:
        tok = tk.next()
        key = tok.upper()
        if key == "CHANNELS":
            n = int(tk.floats(1)[0])
            joints[idx].channels = [tk.next() for _ in range(n)]
        elif key == "JOINT":
            _parse_joint(tk, tk.next(), idx, joints)
        elif key == "END":
            tk.expect("Site")
            tk.expect("{")
            tk.expect("OFFSET")
            joints.append(_Joint(f"{name}_end", idx, tk.floats(3), []))
            tk.expect("}")
        elif key == "}":
            return
        else:
            raise ValueError(
                f"{tk.source}: line {tk.items[tk.i - 1][1]}: unexpected {tok!r} in joint {name!r}"
            )


def parse_bvh(path: str | Path) -> tuple[list[_Joint], float, np.ndarray]:
    """Joints, frame time and motion data [T, channels] of a BVH file."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as e:
        raise ValueError(f"{path}: cannot read BVH ({e.strerror})") from None
    tk = _Tokens(text, str(path))
    tk.expect("HIERARCHY")
    tk.expect("ROOT")
    joints: list[_Joint] = []
    _parse_joint(tk, tk.next(), -1, joints)
    tk.expect("MOTION")
    tk.expect("Frames:")
    frames = int(tk.floats(1)[0])
    tk.expect("Frame")
    tk.expect("Time:")
    frame_time = float(tk.floats(1)[0])
    nch = sum(len(j.channels) for j in joints)
    values = tk.floats(frames * nch).reshape(frames, nch) if frames else np.zeros((0, nch))
    return joints, frame_time, values


def _world_transforms(joints: list[_Joint], values: np.ndarray):
    """World rotations (scipy) and positions [T, 3] of every joint, in BVH axes and units."""
    T = len(values)
    rots, pos, col = [], [], 0
    for j in joints:
        ch = values[:, col : col + len(j.channels)]
        col += len(j.channels)
        trans = np.tile(j.offset, (T, 1))
        order, angles = "", []
        for k, c in enumerate(j.channels):
            axis, kind = c[0].upper(), c[1:].lower()
            if kind == "position":
                trans[:, _AXES[axis.lower()]] += ch[:, k]
            else:
                order += axis
                angles.append(ch[:, k])
        local = (
            Rotation.from_euler(order, np.stack(angles, -1), degrees=True) if order else Rotation.identity(T)
        )
        if j.parent < 0:
            rots.append(local)
            pos.append(trans)
        else:
            rots.append(rots[j.parent] * local)
            pos.append(pos[j.parent] + rots[j.parent].apply(trans))
    return rots, pos


def _axis_matrix(axes: list[str], source: str) -> np.ndarray:
    """C with ours = C @ bvh, from the BVH axes of our forward, left, up (e.g. ["z", "x", "y"])."""
    C = np.zeros((3, 3))
    for row, a in enumerate(axes):
        a = a.strip().lower()
        sign = -1.0 if a.startswith("-") else 1.0
        if len(axes) != 3 or a.lstrip("+-") not in _AXES:
            raise ValueError(f"{source}: mapping axes must be 3 of x/y/z with optional '-', got {axes}")
        C[row, _AXES[a.lstrip("+-")]] = sign
    if not np.isclose(np.linalg.det(C), 1.0):
        raise ValueError(f"{source}: mapping axes {axes} are not a right-handed rotation of the BVH axes")
    return C


def _leg_indices(names: dict[str, int], mapping: BVHMapping, source: str) -> list[list[int]]:
    """Joint indices [leg][hip, knee, paw]; a leg whose joints are all absent is a missing limb."""
    if sorted(mapping.legs) != sorted(robot.LEGS):
        raise ValueError(f"{source}: mapping legs must be {list(robot.LEGS)}, got {sorted(mapping.legs)}")
    out = []
    for leg in robot.LEGS:
        wanted = list(mapping.legs[leg])
        if len(wanted) != 3:
            raise ValueError(f"{source}: mapping for {leg} needs 3 joints (hip, knee, paw), got {wanted}")
        missing = [n for n in wanted if n not in names]
        if len(missing) == 3:
            raise ValueError(f"{source}: limb {leg} missing from the skeleton (none of {wanted} found)")
        if missing:
            raise ValueError(
                f"{source}: unknown joint names {missing} for {leg} (skeleton has {sorted(names)})"
            )
        out.append([names[n] for n in wanted])
    return out


def load_bvh(path: str | Path, mapping: BVHMapping, loop: bool = True) -> KeypointClip:
    """Keypoint clip (world frame, metres, x forward, z up) of a quadruped BVH file."""
    source = str(path)
    joints, frame_time, values = parse_bvh(path)
    if frame_time <= 0:
        raise ValueError(f"{source}: Frame Time must be > 0, got {frame_time}")
    names = {j.name: i for i, j in enumerate(joints)}
    legs = _leg_indices(names, mapping, source)
    root_name = mapping.root or joints[0].name
    if root_name not in names:
        raise ValueError(f"{source}: unknown root joint {root_name!r} (skeleton has {sorted(names)})")
    C = _axis_matrix(list(mapping.axes), source)
    if len(values) == 0:
        raise ValueError(f"{source}: no motion frames")
    bad = ~np.isfinite(values)
    if bad.any():
        raise ValueError(
            f"{source}: motion data has NaN/inf values (first at frame {int(np.argwhere(bad)[0][0])})"
        )
    rots, pos = _world_transforms(joints, values)
    s = float(mapping.unit_scale)

    def to_ours(p):
        return s * p @ C.T

    keypoints = np.stack([np.stack([to_ours(pos[i]) for i in leg], axis=1) for leg in legs], axis=1)
    R_root = Rotation.from_matrix(C @ rots[names[root_name]].as_matrix() @ C.T)
    return KeypointClip(
        fps=1.0 / frame_time,
        root_pos=to_ours(pos[names[root_name]]),
        root_quat=R_root.as_quat(scalar_first=True),
        keypoints=keypoints,
        loop=loop,
        source=source,
    )

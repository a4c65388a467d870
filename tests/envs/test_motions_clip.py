"""Clip files: keypoint/Go2 clip round trips, BVH loading, bad input, deterministic build."""

from __future__ import annotations

import numpy as np
import pytest

from ampbench.envs.motions.build import build_all, build_clip
from ampbench.envs.motions.bvh import BVHMapping, load_bvh, load_mapping
from ampbench.envs.motions.clip import KeypointClip, MotionClip
from ampbench.envs.motions.gait import generate, walk_config
from ampbench.envs.motions.library import CLIP_DIR

# --- a small quadruped BVH: Y up, Z forward, X left, centimetres ---------------------------
LEGS = {
    "FL": ("LeftShoulder", "LeftElbow", (8, 1, 25)),
    "FR": ("RightShoulder", "RightElbow", (-8, 1, 25)),
    "RL": ("LeftHip", "LeftKnee", (8, -2, -26)),
    "RR": ("RightHip", "RightKnee", (-8, -2, -26)),
}
MAPPING = BVHMapping(
    legs={leg: [a, b, f"{b}_end"] for leg, (a, b, _) in LEGS.items()}, unit_scale=0.01, axes=["z", "x", "y"]
)


def bvh_text(frames: np.ndarray, legs=LEGS) -> str:
    """BVH with 6 root channels and 3 rotation channels (Z X Y) per joint; frames [T, channels]."""
    lines = [
        "HIERARCHY",
        "ROOT Spine",
        "{",
        "  OFFSET 0 0 0",
        "  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation",
    ]
    for upper, lower, off in legs.values():
        lines += [
            f"  JOINT {upper}",
            "  {",
            f"    OFFSET {off[0]} {off[1]} {off[2]}",
            "    CHANNELS 3 Zrotation Xrotation Yrotation",
            f"    JOINT {lower}",
            "    {",
            "      OFFSET 0 -28 0",
            "      CHANNELS 3 Zrotation Xrotation Yrotation",
            "      End Site",
            "      {",
            "        OFFSET 0 -27 0",
            "      }",
            "    }",
            "  }",
        ]
    lines += ["}", "MOTION", f"Frames: {len(frames)}", "Frame Time: 0.02"]
    lines += [" ".join(f"{v:.6f}" for v in row) for row in frames]
    return "\n".join(lines) + "\n"


def motion(T: int = 6, nlegs: int = 4) -> np.ndarray:
    """Root moving forward and turning; shoulders/hips swinging about X; knees bent."""
    rows = []
    for i in range(T):
        row = [0.0, 48.0, 10.0 * i, 0.0, 0.0, 5.0 * i]
        for k in range(nlegs):
            row += [0.0, 10.0 * np.sin(i + k), 0.0, 2.0 * k, -20.0, 0.0]
        rows.append(row)
    return np.array(rows)


def rot(axis: str, deg: float) -> np.ndarray:
    c, s = np.cos(np.radians(deg)), np.sin(np.radians(deg))
    return {
        "X": np.array([[1, 0, 0], [0, c, -s], [0, s, c]]),
        "Y": np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]),
        "Z": np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]),
    }[axis]


def expected_keypoints(frames: np.ndarray) -> np.ndarray:
    """Hand-rolled BVH forward kinematics with 3x3 matrices, then BVH (x, y, z) -> ours (z, x, y)."""
    out = np.zeros((len(frames), 4, 3, 3))
    for t, row in enumerate(frames):
        R0 = rot("Z", row[3]) @ rot("X", row[4]) @ rot("Y", row[5])
        p0 = row[:3]
        for k, (_, _, off) in enumerate(LEGS.values()):
            a = row[6 + 6 * k : 9 + 6 * k]
            b = row[9 + 6 * k : 12 + 6 * k]
            R1 = R0 @ rot("Z", a[0]) @ rot("X", a[1]) @ rot("Y", a[2])
            p1 = p0 + R0 @ np.array(off, float)
            p2 = p1 + R1 @ np.array([0, -28.0, 0])
            R2 = R1 @ rot("Z", b[0]) @ rot("X", b[1]) @ rot("Y", b[2])
            p3 = p2 + R2 @ np.array([0, -27.0, 0])
            out[t, k] = np.stack((p1, p2, p3))[:, [2, 0, 1]] * 0.01
    return out


def test_bvh_loader_matches_hand_fk(tmp_path):
    frames = motion()
    path = tmp_path / "dog.bvh"
    path.write_text(bvh_text(frames))
    clip = load_bvh(path, MAPPING)
    np.testing.assert_allclose(clip.keypoints, expected_keypoints(frames), atol=1e-9)
    np.testing.assert_allclose(clip.root_pos, frames[:, [2, 0, 1]] * 0.01, atol=1e-12)
    yaw = np.radians(frames[:, 5])  # a turn about BVH up (y) is a yaw about our z
    np.testing.assert_allclose(
        clip.root_quat, np.stack((np.cos(yaw / 2), 0 * yaw, 0 * yaw, np.sin(yaw / 2)), -1), atol=1e-12
    )
    assert np.isclose(clip.fps, 50.0)


def test_bvh_mapping_from_yaml(tmp_path):
    path = tmp_path / "map.yaml"
    path.write_text(
        "unit_scale: 0.01\naxes: [z, x, y]\nlegs:\n"
        + "".join(f"  {leg}: [{a}, {b}, {b}_end]\n" for leg, (a, b, _) in LEGS.items())
        + "retarget:\n  stance_depth: 0.27\n"
    )
    m = load_mapping(path)
    assert m.legs == MAPPING.legs and m.unit_scale == 0.01 and m.retarget.stance_depth == 0.27
    (tmp_path / "bad.yaml").write_text("unit_scal: 0.01\n")
    with pytest.raises(ValueError, match=r"bad\.yaml: bad BVH mapping"):
        load_mapping(tmp_path / "bad.yaml")


def test_bvh_missing_limb(tmp_path):
    legs = {k: v for k, v in LEGS.items() if k != "RR"}
    path = tmp_path / "three_legs.bvh"
    path.write_text(bvh_text(motion(nlegs=3), legs))
    with pytest.raises(ValueError, match=r"three_legs\.bvh: limb RR missing"):
        load_bvh(path, MAPPING)


def test_bvh_unknown_joint_names(tmp_path):
    path = tmp_path / "dog.bvh"
    path.write_text(bvh_text(motion()))
    bad = BVHMapping(
        legs={**MAPPING.legs, "FL": ["LeftShoulder", "LeftElbw", "LeftElbow_end"]}, axes=MAPPING.axes
    )
    with pytest.raises(ValueError, match=r"dog\.bvh: unknown joint names \['LeftElbw'\] for FL"):
        load_bvh(path, bad)
    with pytest.raises(ValueError, match="right-handed"):
        load_bvh(path, BVHMapping(legs=MAPPING.legs, axes=["z", "x", "-y"]))


def test_bvh_bad_content(tmp_path):
    nan = motion()
    nan[3, 8] = np.nan
    (tmp_path / "nan.bvh").write_text(bvh_text(nan))
    with pytest.raises(ValueError, match=r"nan\.bvh: motion data has NaN/inf values \(first at frame 3\)"):
        load_bvh(tmp_path / "nan.bvh", MAPPING)
    (tmp_path / "short.bvh").write_text(bvh_text(motion(T=2)))
    with pytest.raises(ValueError, match=r"short\.bvh: .* 2 frames, at least 3"):
        load_bvh(tmp_path / "short.bvh", MAPPING)
    (tmp_path / "cut.bvh").write_text(bvh_text(motion())[:-200])
    with pytest.raises(ValueError, match=r"cut\.bvh: unexpected end of file"):
        load_bvh(tmp_path / "cut.bvh", MAPPING)


def test_keypoint_clip_file_round_trip_and_bad_input(tmp_path):
    clip = generate(walk_config())
    clip.save(tmp_path / "k.npz")
    back = KeypointClip.load(tmp_path / "k.npz")
    np.testing.assert_array_equal(back.keypoints, clip.keypoints)
    assert back.loop and back.fps == clip.fps
    arrays = {
        "fps": 30.0,
        "root_pos": clip.root_pos,
        "root_quat": clip.root_quat,
        "keypoints": clip.keypoints.copy(),
    }
    arrays["keypoints"][7, 2, 1, 0] = np.nan
    np.savez(tmp_path / "nan.npz", **arrays)
    with pytest.raises(ValueError, match=r"nan\.npz: keypoints has NaN/inf values \(first at frame 7\)"):
        KeypointClip.load(tmp_path / "nan.npz")
    np.savez(
        tmp_path / "short.npz",
        fps=30.0,
        root_pos=clip.root_pos[:2],
        root_quat=clip.root_quat[:2],
        keypoints=clip.keypoints[:2],
    )
    with pytest.raises(ValueError, match=r"short\.npz: root_pos has 2 frames, at least 3 needed"):
        KeypointClip.load(tmp_path / "short.npz")
    np.savez(tmp_path / "nokp.npz", fps=30.0, root_pos=clip.root_pos, root_quat=clip.root_quat)
    with pytest.raises(ValueError, match=r"nokp\.npz: missing arrays \['keypoints'\]"):
        KeypointClip.load(tmp_path / "nokp.npz")
    np.savez(
        tmp_path / "shape.npz",
        fps=30.0,
        root_pos=clip.root_pos,
        root_quat=clip.root_quat,
        keypoints=clip.keypoints[:, :3],
    )
    with pytest.raises(ValueError, match=r"shape\.npz: keypoints has shape \(55, 3, 3, 3\)"):
        KeypointClip.load(tmp_path / "shape.npz")
    (tmp_path / "junk.npz").write_text("not a zip")
    with pytest.raises(ValueError, match=r"junk\.npz: not a readable \.npz"):
        KeypointClip.load(tmp_path / "junk.npz")


def test_motion_clip_round_trip(tmp_path):
    clip = build_clip("trot")
    clip.save(tmp_path / "trot.npz")
    back = MotionClip.load(tmp_path / "trot.npz")
    for name in MotionClip.ARRAYS:
        np.testing.assert_array_equal(getattr(back, name), getattr(clip, name))
    assert back.name == "trot" and back.loop and back.fps == clip.fps
    assert float(np.load(tmp_path / "trot.npz")["mean_forward_speed"]) == clip.mean_forward_speed


def test_build_is_deterministic_and_matches_shipped_clips(tmp_path):
    a = build_all(tmp_path / "a")
    b = build_all(tmp_path / "b")
    for pa, pb in zip(a, b):
        assert pa.read_bytes() == pb.read_bytes()
        shipped = MotionClip.load(CLIP_DIR / pa.name)
        fresh = MotionClip.load(pa)
        for name in MotionClip.ARRAYS:
            np.testing.assert_allclose(getattr(shipped, name), getattr(fresh, name), atol=1e-12)
    assert sorted(p.name for p in a) == ["trot.npz", "walk.npz"]

"""AMP_for_hardware motion files: layout, round trip, toe check, bad input, weights, cycle offsets.

Every file here is written by the tests themselves (from ampbench's own synthetic clips or from
hand-made trajectories); no third-party mocap.
"""

from __future__ import annotations

import json
import math
import warnings

import numpy as np
import pytest
import torch

from ampbench.commands.cli import main
from ampbench.envs.go2 import robot
from ampbench.envs.motions.amp_hardware import read_amp_hardware
from ampbench.envs.motions.clip import MotionClip
from ampbench.envs.motions.kinematics import forward_kinematics
from ampbench.envs.motions.library import MotionLibrary, load_clip

DT = robot.CONTROL_DT


def frames_of(clip: MotionClip, toe=None) -> list[list[float]]:
    """61-number rows written by hand from a clip: pos, quat x y z w, joints, toes, vels, toe vels 0."""
    T = clip.num_frames
    quat_xyzw = clip.root_quat[:, [1, 2, 3, 0]]
    toe = clip.foot_pos.reshape(T, 12) if toe is None else toe.reshape(T, 12)
    x = np.concatenate(
        [
            clip.root_pos,
            quat_xyzw,
            clip.joint_pos,
            toe,
            clip.base_lin_vel,
            clip.base_ang_vel,
            clip.joint_vel,
            np.zeros((T, 12)),
        ],
        axis=1,
    )
    return x.tolist()


def write_file(path, frames, loop_mode="Wrap", frame_duration=0.021, weight=1.0, pos=True, rot=False):
    path.write_text(
        json.dumps(
            {
                "LoopMode": loop_mode,
                "FrameDuration": frame_duration,
                "EnableCycleOffsetPosition": pos,
                "EnableCycleOffsetRotation": rot,
                "MotionWeight": weight,
                "Frames": frames,
            }
        )
    )
    return path


def turned(clip: MotionClip, yaw: float) -> MotionClip:
    """The clip with its root turned by a fixed yaw, so that x y z w and w x y z differ."""
    q = np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])
    w1, v1 = q[0], q[1:]
    w2, v2 = clip.root_quat[:, :1], clip.root_quat[:, 1:]
    quat = np.concatenate([w1 * w2 - (v2 @ v1)[:, None], w1 * v2 + w2 * v1 + np.cross(v1, v2)], axis=1)
    return MotionClip(**{**clip.__dict__, "root_quat": quat})


def test_columns_map_onto_the_clip(tmp_path):
    trot = turned(load_clip("trot"), 0.7)
    path = write_file(tmp_path / "trot02.txt", frames_of(trot), frame_duration=0.025, weight=2.5, rot=True)
    clip, check = read_amp_hardware(path)
    assert clip.name == "trot02" and clip.loop and clip.fps == pytest.approx(40.0) and clip.weight == 2.5
    assert clip.cycle_offset_pos and clip.cycle_offset_rot
    np.testing.assert_allclose(clip.root_quat, trot.root_quat, atol=1e-12)  # x y z w in the file
    assert clip.root_quat[0, 0] == pytest.approx(math.cos(0.35))  # w first in ampbench
    for name in ("root_pos", "joint_pos", "joint_vel", "foot_pos", "base_lin_vel", "base_ang_vel"):
        np.testing.assert_allclose(getattr(clip, name), getattr(trot, name), atol=1e-12, err_msg=name)
    np.testing.assert_array_equal(clip.foot_contact, trot.foot_contact)  # same contact rule as retargeting
    assert check.ok and check.max_error < 1e-9 and check.out_of_range == 0
    clamp, _ = read_amp_hardware(write_file(tmp_path / "c.json", frames_of(trot), loop_mode="Clamp"))
    assert not clamp.loop and clamp.weight == 1.0


def test_import_export_import_round_trip(tmp_path, capsys):
    src = write_file(tmp_path / "walk_src.json", frames_of(load_clip("walk")), weight=3.0, rot=True)
    assert main(["motions", "import", str(src), "--out", str(tmp_path / "a.npz")]) == 0
    out = capsys.readouterr().out
    assert "55 frames, 1.134 s" in out and "MotionWeight 3" in out and "largest difference 0.0 mm" in out
    assert (
        main(
            [
                "motions",
                "export",
                str(tmp_path / "a.npz"),
                "--format",
                "amp_hardware",
                "--out",
                str(tmp_path / "b.json"),
            ]
        )
        == 0
    )
    assert main(["motions", "import", str(tmp_path / "b.json"), "--out", str(tmp_path / "c.npz")]) == 0
    a, c = MotionClip.load(tmp_path / "a.npz"), MotionClip.load(tmp_path / "c.npz")
    assert (a.loop, a.weight, a.cycle_offset_pos, a.cycle_offset_rot) == (c.loop, c.weight, True, True)
    assert a.weight == 3.0 and c.fps == pytest.approx(a.fps, rel=1e-14)
    for name in MotionClip.ARRAYS:
        np.testing.assert_array_equal(getattr(c, name), getattr(a, name), err_msg=name)
    # toe velocities are the forward differences of the base-frame toes (the format's data convention)
    rows = np.array(json.loads((tmp_path / "b.json").read_text())["Frames"])
    assert rows.shape == (55, 61)
    np.testing.assert_allclose(rows[3, 49:61], (a.foot_pos[4] - a.foot_pos[3]).ravel() / a.dt, atol=1e-9)


def test_shipped_clip_exports_and_reimports(tmp_path):
    assert main(["motions", "export", "trot", "--out", str(tmp_path / "trot.json")]) == 0
    data = json.loads((tmp_path / "trot.json").read_text())
    assert data["LoopMode"] == "Wrap" and data["FrameDuration"] == pytest.approx(
        load_clip("trot").dt, rel=1e-15
    )
    assert data["MotionWeight"] == 1.0 and len(data["Frames"]) == 40
    back, check = read_amp_hardware(tmp_path / "trot.json")
    shipped = load_clip("trot")
    for name in MotionClip.ARRAYS:
        np.testing.assert_allclose(getattr(back, name), getattr(shipped, name), atol=1e-12, err_msg=name)
    assert check.max_error < 1e-12


def test_toe_check_warns_for_a_tampered_file(tmp_path, capsys):
    walk = load_clip("walk")
    toe = walk.foot_pos.copy()
    toe[7, 2] += [0.0, 0.0, 0.02]  # RL toe of frame 7 moved 2 cm
    path = write_file(tmp_path / "tampered.json", frames_of(walk, toe))
    assert main(["motions", "import", str(path), "--out", str(tmp_path / "t.npz")]) == 0
    cap = capsys.readouterr()
    assert "largest difference 20.0 mm (frame 7, RL)" in cap.out
    assert cap.err.startswith("warning: ") and "up to 2.0 cm (frame 7, RL" in cap.err
    assert (tmp_path / "t.npz").is_file()  # imported anyway, with the warning
    with pytest.warns(UserWarning, match="differ from ampbench's Go2 forward kinematics"):
        load_clip(str(path))
    toe[7, 2] -= [0.0, 0.0, 0.011]  # 9 mm: under the 1 cm limit, no warning
    path = write_file(tmp_path / "ok.json", frames_of(walk, toe))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        load_clip(str(path))


def a1_feet(q: np.ndarray) -> np.ndarray:
    """Foot positions of an A1-sized leg chain (hip offsets 0.1805/0.047, hip link 0.0838, links 0.2 m)."""
    hip = np.array([[0.1805, 0.047, 0], [0.1805, -0.047, 0], [-0.1805, 0.047, 0], [-0.1805, -0.047, 0]])
    side = np.array([1.0, -1.0, 1.0, -1.0])
    q1, q2, q3 = q[..., 0], q[..., 1], q[..., 2]
    x = -0.2 * np.sin(q2) - 0.2 * np.sin(q2 + q3)
    y = 0.0838 * side + 0 * q1
    z = -0.2 * np.cos(q2) - 0.2 * np.cos(q2 + q3)
    c, s = np.cos(q1), np.sin(q1)
    return hip + np.stack((x, c * y - s * z, s * y + c * z), -1)


def test_toe_check_warns_for_another_robots_geometry(tmp_path, capsys):
    trot = load_clip("trot")
    q = trot.joint_pos.reshape(-1, 4, 3)
    toe = a1_feet(q)
    expected = np.linalg.norm(toe - forward_kinematics(q), axis=-1).max()
    assert expected > 0.02  # the geometries really differ by centimetres
    path = write_file(tmp_path / "a1_trot.json", frames_of(trot, toe))
    assert main(["motions", "import", str(path), "--out", str(tmp_path / "a1.npz")]) == 0
    cap = capsys.readouterr()
    assert f"largest difference {expected * 1000:.1f} mm" in cap.out
    assert "another robot" in cap.err and f"up to {expected * 100:.1f} cm" in cap.err


def _rows(n=5):
    return frames_of(load_clip("trot"))[:n]


BAD_FILES = {
    "columns": (lambda p: write_file(p, [r[:60] for r in _rows()]), "frame 0 has 60 numbers, expected 61"),
    "nan": (
        lambda p: p.write_text(
            json.dumps({"LoopMode": "Wrap", "FrameDuration": 0.02, "Frames": _rows()}).replace(
                str(_rows()[2][9]), "NaN", 1
            )
        ),
        "NaN/inf in frame 2 column 9",
    ),
    "frames": (lambda p: write_file(p, _rows(2)), "2 frames, at least 3 needed"),
    "loopmode": (lambda p: write_file(p, _rows(), loop_mode="Bounce"), "unknown LoopMode 'Bounce'"),
    "json": (lambda p: p.write_text("LoopMode: Wrap\nFrames: [1, 2]\n"), "not a JSON motion file"),
    "duration": (lambda p: write_file(p, _rows(), frame_duration=0), "FrameDuration must be positive"),
    "weight": (lambda p: write_file(p, _rows(), weight=-1), "MotionWeight must be >= 0"),
}


@pytest.mark.parametrize("case", sorted(BAD_FILES))
def test_bad_file_is_one_line_error_and_writes_nothing(tmp_path, capsys, case):
    make, message = BAD_FILES[case]
    path = tmp_path / "bad.json"
    make(path)
    assert main(["motions", "import", str(path), "--out", str(tmp_path / "x.npz")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("ampbench: error: ") and err.count("\n") == 1, err
    assert f"{path}: " in err and message in err, err
    assert not (tmp_path / "x.npz").exists()
    with pytest.raises(ValueError, match="bad.json"):  # the run-time path gives the same error
        MotionLibrary.from_names([str(path)], None, "cpu", DT)


def test_motion_weight_is_the_sampling_weight(tmp_path):
    from ampbench.composition.builders import build_motion_library
    from ampbench.composition.compose import compose_run

    walk, trot = load_clip("walk"), load_clip("trot")
    a = write_file(tmp_path / "a.json", frames_of(walk), weight=3)
    b = write_file(tmp_path / "b.json", frames_of(trot), weight=1)
    cfg = compose_run([f"motion.clips=[{a},{b}]"])
    lib = build_motion_library(cfg, torch.device("cpu"))
    torch.testing.assert_close(lib.weights, torch.tensor([0.75, 0.25]))
    n = 200_000
    clip = lib.sample_clips(n, torch.Generator().manual_seed(0))
    # binomial std of the fraction: sqrt(0.75 * 0.25 / n) = 0.00097, so 0.005 is about 5 std
    assert abs((clip == 0).float().mean().item() - 0.75) < 0.005
    # explicit motion.weights replace the files' MotionWeight
    lib = build_motion_library(
        compose_run([f"motion.clips=[{a},{b}]", "motion.weights=[1,1]"]), torch.device("cpu")
    )
    torch.testing.assert_close(lib.weights, torch.tensor([0.5, 0.5]))
    # imported clips keep their MotionWeight in the .npz
    for src in (a, b):
        assert main(["motions", "import", str(src), "--out", str(src.with_suffix(".npz"))]) == 0
    lib = MotionLibrary.from_names([str(a.with_suffix(".npz")), str(b.with_suffix(".npz"))], None, "cpu", DT)
    clip = lib.sample_clips(n, torch.Generator().manual_seed(1))
    assert abs((clip == 0).float().mean().item() - 0.75) < 0.005


def arc_clip(T=21, radius=2.0, turn=0.6, duration=1.0):
    """Root on a circle: heading goes from 0 to ``turn`` rad over the clip, moving along its heading."""
    th = np.linspace(0.0, turn, T)
    pos = np.stack((radius * np.sin(th), radius * (1 - np.cos(th)), np.full(T, 0.3)), -1)
    quat = np.stack((np.cos(th / 2), np.zeros(T), np.zeros(T), np.sin(th / 2)), -1)
    q = np.tile(robot.HOME_POSE, (T, 1))
    feet = forward_kinematics(q.reshape(T, 4, 3))
    return MotionClip(
        name="arc",
        fps=(T - 1) / duration,
        loop=True,
        root_pos=pos,
        root_quat=quat,
        joint_pos=q,
        joint_vel=np.zeros((T, 12)),
        foot_pos=feet,
        base_lin_vel=np.zeros((T, 3)),
        base_ang_vel=np.zeros((T, 3)),
        foot_contact=np.ones((T, 4), bool),
    )


@pytest.mark.parametrize("pos,rot", [(True, True), (True, False), (False, False)])
def test_cycle_offsets(tmp_path, pos, rot):
    arc = arc_clip()
    path = write_file(tmp_path / "arc.json", frames_of(arc), frame_duration=arc.dt, pos=pos, rot=rot)
    lib = MotionLibrary.from_names([str(path)], None, "cpu", DT)
    k, tau = 3, 0.25  # 3 cycles plus 5 frames
    st = lib.state_at(torch.zeros(1, dtype=torch.long), torch.tensor([k * 1.0 + tau]))
    th0 = 0.6 * tau
    if rot:  # turning and travelling accumulate: the root continues along the same circle
        th = k * 0.6 + th0
        want = [2 * math.sin(th), 2 * (1 - math.cos(th)), 0.3]
    elif pos:  # travel accumulates (the chord each cycle), heading restarts
        want = [
            2 * math.sin(th0) + k * 2 * math.sin(0.6),
            2 * (1 - math.cos(th0)) + k * 2 * (1 - math.cos(0.6)),
            0.3,
        ]
        th = th0
    else:  # the root jumps back to the clip's start every cycle
        want, th = [2 * math.sin(th0), 2 * (1 - math.cos(th0)), 0.3], th0
    np.testing.assert_allclose(st.root_pos[0].numpy(), want, atol=1e-5)
    yaw = 2 * math.atan2(st.root_quat[0, 3].item(), st.root_quat[0, 0].item())
    assert math.remainder(yaw - th, 2 * math.pi) == pytest.approx(0.0, abs=1e-5)


def test_clamp_mode_holds_the_last_frame(tmp_path):
    arc = arc_clip()
    path = write_file(
        tmp_path / "arc.json", frames_of(arc), frame_duration=arc.dt, loop_mode="Clamp", rot=True
    )
    lib = MotionLibrary.from_names([str(path)], None, "cpu", DT)
    st = lib.state_at(torch.zeros(2, dtype=torch.long), torch.tensor([1.0, 7.5]))
    np.testing.assert_allclose(st.root_pos.numpy(), np.tile(arc.root_pos[-1], (2, 1)), atol=1e-6)

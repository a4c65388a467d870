"""`ampbench motions build|show|retarget` through the CLI entry point."""

from __future__ import annotations

import numpy as np
import pytest

from ampbench.commands.cli import main
from ampbench.envs.motions.clip import MotionClip
from ampbench.envs.motions.gait import generate, trot_config
from ampbench.envs.motions.library import CLIP_DIR
from tests.envs.test_motions_clip import LEGS, bvh_text, motion


def test_build_writes_the_shipped_clips(tmp_path, capsys):
    assert main(["motions", "build", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "walk.npz: 55 frames, 1.134 s" in out and "trot.npz: 40 frames, 0.819 s" in out
    for name in ("walk", "trot"):
        fresh, shipped = MotionClip.load(tmp_path / f"{name}.npz"), MotionClip.load(CLIP_DIR / f"{name}.npz")
        np.testing.assert_allclose(fresh.joint_pos, shipped.joint_pos, atol=1e-12)


def test_show_writes_pngs_and_recording(tmp_path, monkeypatch, capsys):
    pytest.importorskip("rerun")
    import rerun.chunk

    monkeypatch.setenv("RERUN", "off")  # the recording is skipped, and the CLI says so
    assert main(["motions", "show", "trot", "--out", str(tmp_path)]) == 0
    assert not (tmp_path / "trot.rrd").exists() and "no .rrd written" in capsys.readouterr().out
    monkeypatch.setenv("RERUN", "on")  # the shared test setup turns rerun off

    assert main(["motions", "show", "walk", "--out", str(tmp_path)]) == 0
    for suffix in ("_joints.png", "_contacts.png"):
        data = (tmp_path / f"walk{suffix}").read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 5000
    rows: dict[str, int] = {}
    for chunk in rerun.chunk.RrdReader(tmp_path / "walk.rrd").stream():
        rows[chunk.entity_path] = rows.get(chunk.entity_path, 0) + chunk.num_rows
    assert rows["/world/go2/legs"] == 55 and rows["/joints/FL_thigh"] == 55 and rows["/world/go2/feet"] == 55


def test_retarget_keypoint_file_and_bvh(tmp_path):
    generate(trot_config()).save(tmp_path / "dog.npz")
    assert main(["motions", "retarget", str(tmp_path / "dog.npz"), "--out", str(tmp_path / "go2.npz")]) == 0
    clip = MotionClip.load(tmp_path / "go2.npz")
    shipped = MotionClip.load(CLIP_DIR / "trot.npz")
    np.testing.assert_allclose(clip.joint_pos, shipped.joint_pos, atol=1e-12)
    assert clip.name == "go2"

    (tmp_path / "dog.bvh").write_text(bvh_text(motion(T=8)))
    (tmp_path / "map.yaml").write_text(
        "unit_scale: 0.01\nlegs:\n"
        + "".join(f"  {leg}: [{a}, {b}, {b}_end]\n" for leg, (a, b, _) in LEGS.items())
    )
    assert (
        main(
            [
                "motions",
                "retarget",
                str(tmp_path / "dog.bvh"),
                "--mapping",
                str(tmp_path / "map.yaml"),
                "--out",
                str(tmp_path / "bvh.npz"),
                "--no-loop",
            ]
        )
        == 0
    )
    assert MotionClip.load(tmp_path / "bvh.npz").num_frames == 8


def test_bad_input_is_one_line_error(tmp_path, capsys):
    assert main(["motions", "show", "gallop", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("ampbench: error: ") and "no motion clip 'gallop'" in err and err.count("\n") == 1
    (tmp_path / "x.bvh").write_text(bvh_text(motion()))
    assert main(["motions", "retarget", str(tmp_path / "x.bvh"), "--out", str(tmp_path / "y.npz")]) == 2
    assert "x.bvh: a BVH needs --mapping" in capsys.readouterr().err

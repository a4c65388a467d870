"""`ampbench view`: the .rrd read back with rerun's own CLI holds the expected entities."""

import re
import subprocess
import sys

import numpy as np
import pytest

from tests.analysis._analysis_fixtures import config, metric_rows, synthetic_rollout, write_run
from ampbench.commands.cli import main as cli_main
from ampbench.envs.go2 import robot

pytest.importorskip("rerun")
mujoco = pytest.importorskip("mujoco")


def go2_rollout(frames_per_cycle: int = 20, cycles: int = 10) -> dict:
    """The synthetic gait with body poses from the real Go2 MJCF's forward kinematics."""
    from ampbench.analysis.snapshots import mjcf_path

    model = mujoco.MjModel.from_xml_path(str(mjcf_path()))
    data = mujoco.MjData(model)
    T = frames_per_cycle * cycles
    ev = synthetic_rollout(
        period=frames_per_cycle, cycles=cycles, command=np.r_[np.full(T // 2, 0.5), np.full(T - T // 2, 1.5)]
    )
    names = [model.body(i).name for i in range(1, model.nbody)]
    pos, quat = np.zeros((T, len(names), 3)), np.zeros((T, len(names), 4))
    for t in range(T):
        data.qpos[:7] = [0.02 * t, 0.0, 0.3, 1.0, 0.0, 0.0, 0.0]
        data.qpos[7:19] = ev["joint_pos"][t]
        mujoco.mj_kinematics(model, data)
        pos[t], quat[t] = data.xpos[1:], data.xquat[1:]
    ev.update(body_pos=pos, body_quat=quat, body_names=np.array(names), base_pos=pos[:, 0])
    return ev


def rrd_entities(path) -> dict[str, list[int]]:
    """Entity path -> row counts of its chunks, from `rerun rrd print` (after `rrd verify`)."""
    verify = subprocess.run(
        [sys.executable, "-m", "rerun", "rrd", "verify", str(path)], capture_output=True, text=True
    )
    assert verify.returncode == 0, verify.stderr
    out = subprocess.run(
        [sys.executable, "-m", "rerun", "rrd", "print", str(path)], capture_output=True, text=True, check=True
    ).stdout
    found: dict[str, list[int]] = {}
    for rows, entity in re.findall(r"with (\d+) rows \([^)]*\) - (/\S+) - data columns", out):
        found.setdefault(entity, []).append(int(rows))
    return found


def test_view_writes_rrd_with_bodies_ghost_contacts_and_plots(tmp_path, capsys):
    ev = go2_rollout()
    T = len(ev["time"])
    run = write_run(
        tmp_path / "exp",
        "r0",
        config("sac_amp"),
        metric_rows(np.arange(3.0), task_reward=np.ones(3)),
        eval_npz=ev,
    )
    assert cli_main(["view", str(run)]) == 0
    assert "view.rrd" in capsys.readouterr().out
    ents = rrd_entities(run / "view.rrd")
    for body in [str(n) for n in ev["body_names"]]:
        assert sum(ents[f"/world/robot/{body}"]) == T, body  # one pose per frame
        assert f"/world/robot/{body}/geom_0" in ents  # MJCF geometry
        assert sum(ents[f"/world/reference/{body}"]) == T  # the ghost
    for name in robot.JOINT_NAMES:
        assert sum(ents[f"/plots/joints/{name}"]) == T
    for leg in robot.LEGS:
        assert sum(ents[f"/plots/contact/{leg}"]) == T
    for e in (
        "/plots/reward/task",
        "/plots/reward/style",
        "/plots/discriminator/output",
        "/plots/command/vx",
        "/plots/base_velocity/x",
        "/plots/base_velocity/z",
    ):
        assert sum(ents[e]) == T, e
    assert sum(ents["/world/contacts"]) == T
    assert "/world/ground" in ents and "/notes" in ents


def test_view_records_eval_first_when_missing(tmp_path, monkeypatch):
    run = write_run(
        tmp_path / "exp", "r0", config("sac_amp"), metric_rows(np.arange(3.0), task_reward=np.ones(3))
    )
    calls = []

    def fake_evaluate(run_dir, out=None):  # stands in for the checkpoint rollout (tested by the platform)
        calls.append(run_dir)
        np.savez(run_dir / "eval.npz", **go2_rollout(cycles=4))
        return run_dir / "eval.npz"

    import ampbench.composition.evaluate

    monkeypatch.setattr(ampbench.composition.evaluate, "evaluate_run", fake_evaluate)
    out = tmp_path / "custom.rrd"
    assert cli_main(["view", str(run), "--out", str(out)]) == 0
    assert calls == [run] and out.is_file()
    assert "/world/robot/base" in rrd_entities(out)


def test_view_bad_input(tmp_path, capsys):
    assert cli_main(["view", str(tmp_path / "nope")]) == 2
    assert "not a run folder" in capsys.readouterr().err
    ev = synthetic_rollout()
    del ev["body_pos"]
    run = write_run(
        tmp_path / "exp",
        "r1",
        config("sac_amp"),
        metric_rows(np.arange(3.0), task_reward=np.ones(3)),
        eval_npz=ev,
    )
    assert cli_main(["view", str(run)]) == 2
    assert "run exp/r1: eval.npz lacks body_pos" in capsys.readouterr().err


def test_ghost_stays_in_step_with_front_left_touchdowns():
    from ampbench.analysis.config import AnalysisConfig
    from ampbench.analysis.sources import load_clips, reference_segment
    from ampbench.analysis.view import ghost_frames

    clips, why = load_clips(["walk", "trot"])
    if why:
        pytest.skip(why)
    cfg = AnalysisConfig()
    ev = synthetic_rollout(period=20, cycles=6, command=np.r_[np.full(60, 0.0), np.full(60, 10.0)])
    frames = ghost_frames(ev, clips, cfg)
    slow = min(clips, key=lambda k: clips[k].mean_forward_speed)
    fast = max(clips, key=lambda k: clips[k].mean_forward_speed)
    assert [k for k, _ in frames] == [slow] * 60 + [fast] * 60
    for t in (20, 40, 60, 80, 100):  # the robot's FL touchdowns
        key, f = frames[t]
        td = reference_segment(clips[key], cfg, repeats=2).cycles[0][0] % clips[key].period_frames
        assert f == td
        # Between touchdowns the clip advances at its own rate: 5 control steps of 0.03 s later.
        key5, f5 = frames[t + 5]
        assert f5 == round(td + 5 * 0.03 / clips[key].dt) % clips[key].period_frames

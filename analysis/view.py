"""`ampbench view`: a rerun recording (.rrd) of a run's evaluation rollout with the reference ghost."""

from __future__ import annotations

import contextlib
import os
from pathlib import Path
from typing import Callable, Optional

import numpy as np

from ampbench.analysis.config import AnalysisConfig
from ampbench.analysis.gait import stance_from_force, touchdowns
from ampbench.analysis.snapshots import mjcf_path
from ampbench.analysis.sources import load_clips, load_eval, nearest_clip, reference_segment
from ampbench.envs.go2 import robot
from ampbench.core.errors import UserError

GHOST_OFFSET = np.array([0.0, 0.6, 0.0])  # the ghost walks beside the robot (m, world y)
ROBOT_RGBA = (150, 150, 160, 255)
GHOST_RGBA = (80, 170, 255, 90)


def import_rerun():
    """rerun-sdk, or a UserError saying how to install it."""
    try:
        import rerun as rr
    except ImportError:
        raise UserError("ampbench view needs rerun-sdk: pip install 'ampbench[viz]'") from None
    return rr


@contextlib.contextmanager
def _rerun_enabled():
    """The user asked for an .rrd file: RERUN=off in the environment must not silently empty it."""
    old = os.environ.get("RERUN")
    os.environ["RERUN"] = "on"
    try:
        yield
    finally:
        if old is None:
            os.environ.pop("RERUN", None)
        else:
            os.environ["RERUN"] = old


def _xyzw(q_wxyz: np.ndarray) -> np.ndarray:
    return np.asarray(q_wxyz)[..., [1, 2, 3, 0]]


def log_geometry(rec, rr, model, root: str, body_names: list[str], rgba) -> None:
    """Each body's MJCF geoms as static rerun shapes in the body's frame."""
    import mujoco

    G = mujoco.mjtGeom
    for name in body_names:
        bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)
        if bid < 0:
            continue
        for k, g in enumerate(np.flatnonzero(model.geom_bodyid == bid)):
            t, size, pos = model.geom_type[g], model.geom_size[g], model.geom_pos[g]
            quat = rr.Quaternion(xyzw=_xyzw(model.geom_quat[g]))
            path = f"{root}/{name}/geom_{k}"
            if t == G.mjGEOM_BOX:
                shape = rr.Boxes3D(
                    half_sizes=[size], centers=[pos], quaternions=[quat], colors=[rgba], fill_mode="solid"
                )
            elif t == G.mjGEOM_SPHERE:
                shape = rr.Ellipsoids3D(
                    half_sizes=[[size[0]] * 3], centers=[pos], colors=[rgba], fill_mode="solid"
                )
            elif t == G.mjGEOM_CAPSULE:
                # rerun capsules run from their origin along +z; MuJoCo's are centred on the geom.
                start = pos + _rotate(model.geom_quat[g], np.array([0.0, 0.0, -size[1]]))
                shape = rr.Capsules3D(
                    lengths=[2 * size[1]],
                    radii=[size[0]],
                    translations=[start],
                    quaternions=[quat],
                    colors=[rgba],
                )
            elif t == G.mjGEOM_CYLINDER:
                shape = rr.Cylinders3D(
                    lengths=[2 * size[1]],
                    radii=[size[0]],
                    centers=[pos],
                    quaternions=[quat],
                    colors=[rgba],
                    fill_mode="solid",
                )
            else:
                continue
            rec.log(path, shape, static=True)


def _rotate(q_wxyz: np.ndarray, v: np.ndarray) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    return Rotation.from_quat(_xyzw(q_wxyz)).apply(v)


def ghost_frames(ev: dict, clips: dict, cfg: AnalysisConfig) -> list[tuple[str, int]]:
    """(clip name, clip frame) per rollout frame: the clip nearest the command, kept in step.

    The clip's phase restarts at its own front-left touchdown whenever the robot's front-left
    foot touches down, so ghost and robot stay in step however fast the policy strides.
    """
    speeds = {n: c.mean_forward_speed for n, c in clips.items()}
    ref_td = {}
    for n, c in clips.items():
        seg = reference_segment(c, cfg, repeats=2)
        ref_td[n] = seg.cycles[0][0] % c.period_frames if seg.cycles else 0
    robot_td = set(
        touchdowns(stance_from_force(ev["foot_contact_force"], cfg.contact_force_threshold)[:, 0]).tolist()
    )
    out, last_td = [], 0
    for t in range(len(ev["time"])):
        if t in robot_td:
            last_td = t
        key = nearest_clip(float(ev["command"][t]), speeds)
        clip = clips[key]
        out.append((key, int(round(ref_td[key] + (t - last_td) * ev["dt"] / clip.dt)) % clip.period_frames))
    return out


def ghost_poses(ev: dict, model, clips: dict, cfg: AnalysisConfig) -> tuple[np.ndarray, np.ndarray]:
    """Body poses [T,B,3], [T,B,4] of the reference ghost, walking beside the robot's base."""
    import mujoco

    data = mujoco.MjData(model)
    names = [str(n) for n in ev["body_names"]]
    ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, n) for n in names]
    T = len(ev["time"])
    pos, quat = np.zeros((T, len(names), 3)), np.zeros((T, len(names), 4))
    for t, (key, f) in enumerate(ghost_frames(ev, clips, cfg)):
        clip = clips[key]
        data.qpos[:3] = np.r_[ev["base_pos"][t, :2], clip.root_pos[f, 2]] + GHOST_OFFSET
        data.qpos[3:7] = clip.root_quat[f]
        data.qpos[7:19] = clip.joint_pos[f]
        mujoco.mj_kinematics(model, data)
        for k, bid in enumerate(ids):
            if bid >= 0:
                pos[t, k], quat[t, k] = data.xpos[bid], data.xquat[bid]
    return pos, quat


def _send_poses(
    rec, rr, root: str, names: list[str], times: np.ndarray, pos: np.ndarray, quat: np.ndarray
) -> None:
    """One Transform3D column per body: the whole trajectory in a single chunk."""
    idx = [rr.TimeColumn("time", duration=times)]
    for k, name in enumerate(names):
        rec.send_columns(
            f"{root}/{name}",
            indexes=idx,
            columns=rr.Transform3D.columns(translation=pos[:, k], quaternion=_xyzw(quat[:, k])),
        )


def _send_scalars(rec, rr, times: np.ndarray, ev: dict, stance: np.ndarray) -> None:
    """Joint angles, contacts, rewards, discriminator output, command and base velocity over time."""
    idx = [rr.TimeColumn("time", duration=times)]
    series = {f"plots/joints/{n}": ev["joint_pos"][:, j] for j, n in enumerate(robot.JOINT_NAMES)}
    series.update({f"plots/contact/{leg}": stance[:, k].astype(float) for k, leg in enumerate(robot.LEGS)})
    series.update(
        {
            "plots/reward/task": ev["task_reward"],
            "plots/reward/style": ev["style_reward"],
            "plots/discriminator/output": ev["disc_output"],
            "plots/command/vx": ev["command"],
            "plots/base_velocity/x": ev["base_lin_vel"][:, 0],
            "plots/base_velocity/z": ev["base_lin_vel"][:, 2],
        }
    )
    for path, values in series.items():
        rec.send_columns(path, indexes=idx, columns=rr.Scalars.columns(scalars=np.asarray(values, float)))


def _send_contacts(rec, rr, times: np.ndarray, ev: dict, stance: np.ndarray) -> None:
    """Feet in stance as red points at the foot positions, per frame."""
    for t in range(len(times)):
        rec.set_time("time", duration=float(times[t]))
        feet = ev["foot_pos"][t][stance[t]]
        rec.log("world/contacts", rr.Points3D(feet, radii=0.025, colors=[(230, 40, 40)]))


def record_view(
    run_dir: Path | str,
    out: Path | str | None = None,
    cfg: AnalysisConfig | None = None,
    record_rollout: Optional[Callable[[Path], Path]] = None,
) -> Path:
    """Write the run's rollout (eval.npz) as an .rrd; returns its path.

    ``record_rollout(run_dir) -> eval.npz path`` records the rollout when the run has none; the
    command passes the platform's checkpoint evaluation (analysis reads runs, it does not build them).
    """
    cfg = cfg or AnalysisConfig()
    run_dir = Path(run_dir)
    name, ev_path = _rollout_path(run_dir, record_rollout)
    ev = load_eval(ev_path, name)
    rr = import_rerun()
    out = Path(out) if out else run_dir / "view.rrd"
    times = np.asarray(ev["time"], float)
    names = [str(n) for n in ev["body_names"]]
    stance = stance_from_force(ev["foot_contact_force"], cfg.contact_force_threshold)
    with _rerun_enabled():
        rec = rr.RecordingStream("ampbench_view", recording_id=name, default_enabled=True)
    rec.save(str(out))
    _log_world(rec, rr)
    notes = [f"run {name}", f"rollout {ev_path}"]
    model = _load_model(notes)
    _log_robot(rec, rr, model, names, times, ev)
    _log_ghost(rec, rr, model, names, times, ev, cfg, notes)
    _send_scalars(rec, rr, times, ev, stance)
    _send_contacts(rec, rr, times, ev, stance)
    rec.log("notes", rr.TextDocument("\n\n".join(notes), media_type="text/markdown"), static=True)
    rec.flush()
    rec.disconnect()
    return out


def _rollout_path(run_dir: Path, record_rollout: Optional[Callable[[Path], Path]]) -> tuple[str, Path]:
    """The run's display name and its eval.npz, recorded with ``record_rollout`` when missing."""
    if not run_dir.is_dir():
        raise UserError(f"{run_dir}: not a run folder")
    name = "/".join(run_dir.resolve().parts[-2:])
    ev_path = run_dir / "eval.npz"
    if not ev_path.is_file():
        if record_rollout is None:
            raise UserError(f"{run_dir}: no eval.npz (record one with `ampbench eval {run_dir}`)")
        ev_path = record_rollout(run_dir)
    return name, ev_path


def _log_world(rec, rr) -> None:
    """Z-up world axes and a flat ground box (static)."""
    rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    rec.log(
        "world/ground",
        rr.Boxes3D(
            half_sizes=[[20, 20, 0.001]],
            centers=[[0, 0, -0.001]],
            colors=[(200, 200, 190, 255)],
            fill_mode="solid",
        ),
        static=True,
    )


def _log_robot(rec, rr, model, names: list[str], times: np.ndarray, ev) -> None:
    """The robot's meshes (or, without the Go2 model, its body origins as points) and their poses."""
    if model is not None:
        log_geometry(rec, rr, model, "world/robot", names, ROBOT_RGBA)
    else:
        rec.send_columns(
            "world/robot_bodies",
            indexes=[rr.TimeColumn("time", duration=times)],
            columns=rr.Points3D.columns(positions=ev["body_pos"].reshape(-1, 3)).partition(
                [len(names)] * len(times)
            ),
        )
    _send_poses(rec, rr, "world/robot", names, times, ev["body_pos"], ev["body_quat"])


def _log_ghost(rec, rr, model, names: list[str], times: np.ndarray, ev, cfg, notes: list[str]) -> None:
    """The reference ghost in step with the robot, or a note why there is none."""
    clips, why = load_clips(["walk", "trot"])
    if model is not None and clips:
        gpos, gquat = ghost_poses(ev, model, clips, cfg)
        log_geometry(rec, rr, model, "world/reference", names, GHOST_RGBA)
        _send_poses(rec, rr, "world/reference", names, times, gpos, gquat)
        notes.append(
            "world/reference: the reference clip nearest the command, in step with the robot's FL touchdowns"
        )
    else:
        notes.append(f"no reference ghost: {why or 'no Go2 model'}")


def _load_model(notes: list[str]):
    """The Go2 MjModel for geometry and the ghost's kinematics, or None with a note why not."""
    try:
        import mujoco

        return mujoco.MjModel.from_xml_path(str(mjcf_path()))
    except Exception as exc:  # a missing or unparsable model only costs the geometry
        notes.append(f"no Go2 geometry ({exc}): bodies shown as points")
        return None

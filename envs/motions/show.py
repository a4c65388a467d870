"""Inspect a Go2 motion clip: joint-angle curves and foot-contact PNGs, and a rerun recording."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ampbench.envs.go2 import robot
from ampbench.envs.motions.clip import MotionClip
from ampbench.envs.motions.kinematics import leg_points
from ampbench.envs.motions.retarget import foot_world, rotation

_LEG_COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:red")


def _times(clip: MotionClip) -> np.ndarray:
    return np.arange(clip.num_frames) * clip.dt


def plot_joints(clip: MotionClip, path: Path) -> Path:
    """One panel per joint type (hip, thigh, calf), one curve per leg, over the clip's time."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = _times(clip)
    q = clip.joint_pos.reshape(-1, 4, 3)
    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    for j, (ax, jt) in enumerate(zip(axes, robot.JOINT_TYPES)):
        for leg, name in enumerate(robot.LEGS):
            ax.plot(t, q[:, leg, j], color=_LEG_COLORS[leg], label=name)
        lo, hi = q[:, :, j].min(), q[:, :, j].max()
        mid = 0.5 * (lo + hi)
        ax.set_ylim(
            min(lo, mid - 0.05) - 0.02, max(hi, mid + 0.05) + 0.02
        )  # keep near-constant joints readable
        ax.set_ylabel(f"{jt} (rad)")
        ax.set_title(f"{jt}: range {lo:.2f} .. {hi:.2f} rad", fontsize=9)
        ax.grid(alpha=0.3)
    axes[0].legend(ncol=4, fontsize=8, loc="upper right")
    axes[-1].set_xlabel("time (s)")
    fig.suptitle(
        f"{clip.name}: joint angles ({clip.num_frames} frames, {clip.duration:.3f} s, "
        f"{clip.mean_forward_speed:.2f} m/s)"
    )
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def plot_contacts(clip: MotionClip, path: Path) -> Path:
    """Stance (bars) and swing (gaps) of each foot over the clip's time."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    dt = clip.dt
    fig, ax = plt.subplots(figsize=(8, 2.6))
    for row, leg in enumerate(robot.LEGS):
        c = clip.foot_contact[:, row]
        # a frame's contact covers [t - dt/2, t + dt/2]
        bars = [((i - 0.5) * dt, dt) for i in np.flatnonzero(c)]
        ax.broken_barh(bars, (row - 0.35, 0.7), color=_LEG_COLORS[row])
        duty = c[: clip.period_frames].mean()
        ax.text(clip.duration + 1.5 * dt, row, f"{duty:.2f}", va="center", fontsize=8)
    ax.set_yticks(range(4), robot.LEGS)
    ax.invert_yaxis()
    ax.set_xlim(-dt, clip.duration + 4 * dt)
    ax.set_xlabel("time (s)   (bars: stance; number: duty factor)")
    ax.set_title(f"{clip.name}: foot contacts")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def record_rerun(clip: MotionClip, path: Path) -> Path | None:
    """``.rrd`` of the Go2 skeleton following the clip kinematically; None if RERUN=off disables it."""
    import rerun as rr

    rec = rr.RecordingStream(f"ampbench_motion_{clip.name}")
    if not rec.is_enabled():
        return None
    rec.save(path)
    half = np.array([0.1881, 0.04675, 0.057])  # trunk box half-sizes (go2_facts)
    rec.log("world/go2/base", rr.Boxes3D(half_sizes=[half], colors=[(160, 160, 160)]), static=True)
    pts = leg_points(clip.joint_pos.reshape(-1, 4, 3))
    R = rotation(clip.root_quat)
    chain = np.stack([pts[k] for k in ("hip", "thigh", "knee", "foot")], axis=2)  # [T, 4, 4, 3]
    feet = foot_world(clip.root_pos, clip.root_quat, clip.foot_pos)
    for i, t in enumerate(_times(clip)):
        rec.set_time("time", duration=float(t))
        w, x, y, z = clip.root_quat[i]
        rec.log(
            "world/go2/base",
            rr.Transform3D(translation=clip.root_pos[i], quaternion=rr.Quaternion(xyzw=[x, y, z, w])),
        )
        strips = [clip.root_pos[i] + R[i].apply(chain[i, leg]) for leg in range(4)]
        rec.log("world/go2/legs", rr.LineStrips3D(strips, radii=0.012, colors=[_rgb(c) for c in _LEG_COLORS]))
        colors = [(20, 20, 20) if c else (230, 60, 60) for c in clip.foot_contact[i]]
        rec.log("world/go2/feet", rr.Points3D(feet[i], radii=robot.FOOT_RADIUS, colors=colors))
        for k, name in enumerate(robot.JOINT_NAMES):
            rec.log(f"joints/{name}", rr.Scalars(float(clip.joint_pos[i, k])))
    rec.flush()
    return path


def _rgb(name: str) -> tuple[int, int, int]:
    from matplotlib.colors import to_rgb

    return tuple(int(255 * v) for v in to_rgb(name))


def show(clip: MotionClip, out_dir: str | Path, rrd: bool = True) -> list[Path]:
    """Write ``<name>_joints.png``, ``<name>_contacts.png`` and (rerun installed) ``<name>.rrd``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = [
        plot_joints(clip, out / f"{clip.name}_joints.png"),
        plot_contacts(clip, out / f"{clip.name}_contacts.png"),
    ]
    if rrd:
        try:
            import rerun  # noqa: F401  (optional dependency: the viz extra)
        except ImportError:
            return paths
        rrd_path = record_rerun(clip, out / f"{clip.name}.rrd")
        if rrd_path is not None:
            paths.append(rrd_path)
    return paths

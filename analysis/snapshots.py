"""Snapshots of a rollout through MuJoCo's offscreen renderer (EGL, then OSMesa), in a subprocess.

Rendering runs in a child process because MUJOCO_GL must be set before mujoco is imported and a
broken GL stack can crash the process; the report only needs the PNG or the reason it failed.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np

BACKENDS = ("egl", "osmesa")


def mjcf_path() -> Path:
    """The project's Go2 MJCF shipped with ampbench.envs.go2."""
    import ampbench.envs.go2 as go2

    return Path(go2.__file__).parent / "go2.xml"


def pick_frames(ev: dict, segments: list[tuple[int, int, float]], per_segment: int = 4) -> list[int]:
    """Frames spread evenly over the second half of each command plateau (the settled gait)."""
    frames: list[int] = []
    for a, b, _ in segments:
        mid = (a + b) // 2
        frames += [int(i) for i in np.linspace(mid, b - 1, per_segment).round()]
    return frames or [int(i) for i in np.linspace(0, len(ev["time"]) - 1, per_segment).round()]


def render_snapshots(eval_path: Path, frames: list[int], out: Path, timeout: float = 120.0) -> str:
    """Render the frames side by side into `out`; returns '' on success or why it is missing."""
    if not mjcf_path().is_file():
        return f"no Go2 model at {mjcf_path()}"
    reasons = []
    for backend in BACKENDS:
        env = {**os.environ, "MUJOCO_GL": backend, "PYOPENGL_PLATFORM": backend}
        cmd = [
            sys.executable,
            "-m",
            "ampbench.analysis.snapshots",
            str(eval_path),
            str(out),
            ",".join(map(str, frames)),
        ]
        try:
            proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=timeout)
        except subprocess.TimeoutExpired:
            reasons.append(f"{backend}: timed out after {timeout:.0f} s")
            continue
        if proc.returncode == 0 and out.is_file():
            return ""
        tail = (proc.stderr.strip().splitlines() or [f"exit status {proc.returncode}"])[-1]
        reasons.append(f"{backend}: {tail[:200]}")
    return "MuJoCo's offscreen renderer is not available (" + "; ".join(reasons) + ")"


def _scene_model():
    """The Go2 MJCF plus a ground plane and a light (the env adds its own ground at run time)."""
    import mujoco

    spec = mujoco.MjSpec.from_file(str(mjcf_path()))
    spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 0.05], rgba=[0.85, 0.85, 0.8, 1])
    spec.worldbody.add_light(pos=[0, 0, 3], dir=[0, 0, -1], type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL)
    model = spec.compile()
    # A brighter head light: the model defines no lights of its own.
    model.vis.headlight.ambient[:] = 0.45
    model.vis.headlight.diffuse[:] = 0.6
    return model


def _render(eval_path: str, out: str, frames: list[int]) -> None:
    """Child-process body: set each frame's qpos, render a side view following the base."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import mujoco

    ev = np.load(eval_path)
    model = _scene_model()
    data = mujoco.MjData(model)
    renderer = mujoco.Renderer(model, 360, 480)
    opt = mujoco.MjvOption()
    opt.geomgroup[:] = 1  # the model's links live in group 3, hidden by default
    cam = mujoco.MjvCamera()
    cam.distance, cam.azimuth, cam.elevation = 1.3, 90.0, -12.0
    images = []
    for f in frames:
        data.qpos[:3], data.qpos[3:7], data.qpos[7:19] = (
            ev["base_pos"][f],
            ev["base_quat"][f],
            ev["joint_pos"][f],
        )
        mujoco.mj_kinematics(model, data)
        cam.lookat[:] = ev["base_pos"][f]
        renderer.update_scene(data, camera=cam, scene_option=opt)
        images.append(renderer.render())
    cols = min(4, len(images))  # one row per command plateau (pick_frames takes 4 from each)
    rows = -(-len(images) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(2.8 * cols, 2.3 * rows), squeeze=False)
    for ax in axes.flat[len(images) :]:
        ax.axis("off")
    for ax, img, f in zip(axes.flat, images, frames):
        ax.imshow(img)
        ax.set_title(f"t = {float(ev['time'][f]):.2f} s, cmd {float(ev['command'][f]):.2f} m/s", fontsize=7)
        ax.axis("off")
    fig.tight_layout()
    fig.savefig(out, dpi=110)


if __name__ == "__main__":
    _render(sys.argv[1], sys.argv[2], [int(x) for x in sys.argv[3].split(",")])

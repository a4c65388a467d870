"""Gait inputs: eval.npz rollouts (split by command plateaus) and the shipped reference clips."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ampbench.analysis.config import AnalysisConfig
from ampbench.analysis.gait import (
    GaitSegment,
    command_segments,
    foot_height,
    gait_cycles,
    stance_from_force,
    stance_from_height,
)
from ampbench.core.errors import UserError

EVAL_KEYS = (
    "dt",
    "time",
    "command",
    "joint_pos",
    "joint_vel",
    "foot_contact_force",
    "foot_pos",
    "base_pos",
    "base_quat",
    "base_lin_vel",
    "task_reward",
    "style_reward",
    "disc_output",
    "body_pos",
    "body_quat",
    "body_names",
)


def load_eval(path: Path, run_name: str) -> dict[str, np.ndarray]:
    """An eval.npz as arrays, checked against the run-store contract; errors name the run."""
    try:
        with np.load(path, allow_pickle=False) as data:
            ev = {k: data[k] for k in data.files}
    except Exception as exc:  # zipfile, pickle and OS errors all mean "not a readable eval.npz"
        raise UserError(f"run {run_name}: unreadable eval.npz ({path}): {exc}") from None
    missing = [k for k in EVAL_KEYS if k not in ev]
    if missing:
        raise UserError(f"run {run_name}: eval.npz lacks {', '.join(missing)}")
    T = len(ev["time"])
    for k in ("command", "joint_pos", "foot_contact_force", "base_lin_vel", "body_pos"):
        if len(ev[k]) != T:
            raise UserError(f"run {run_name}: eval.npz {k} has {len(ev[k])} frames, time has {T}")
    ev["dt"] = float(np.asarray(ev["dt"]))
    return ev


def clips_dir() -> Path:
    """Where the motions package ships its built clips."""
    import ampbench.envs.motions as motions

    return Path(motions.__file__).parent / "clips"


def load_clips(names: list[str]) -> tuple[dict[str, object], str]:
    """The named reference clips, and a reason ('' when all loaded) for any that are missing."""
    try:
        from ampbench.envs.motions.clip import MotionClip
    except ImportError as exc:
        return {}, f"the motion clip module is not importable ({exc})"
    out, missing = {}, []
    for name in names:
        p = clips_dir() / f"{name}.npz"
        if p.is_file():
            try:
                out[name] = MotionClip.load(p)
            except ValueError as exc:
                missing.append(f"{name} ({exc})")
        else:
            missing.append(f"{name} (no {p})")
    return out, ("reference clips not available: " + "; ".join(missing)) if missing else ""


def reference_segment(clip, cfg: AnalysisConfig, repeats: int = 4) -> GaitSegment:
    """A clip's single period tiled `repeats` times, stance from foot height, cycles at FL touchdowns."""
    n = clip.period_frames
    # Tiling one period makes the cut at front-left touchdown possible whatever frame the clip starts on.
    height = foot_height(clip.root_pos[:n], clip.root_quat[:n], clip.foot_pos[:n])
    stance = np.tile(stance_from_height(height, cfg.ref_height_threshold), (repeats, 1))
    joints = np.tile(clip.joint_pos[:n], (repeats, 1))
    cycles = gait_cycles(stance, clip.dt)
    return GaitSegment(
        f"reference {clip.name}", clip.dt, joints, stance, cycles, command=clip.mean_forward_speed
    )


def nearest_clip(command: float, speeds: dict[str, float]) -> str | None:
    """The clip whose mean forward speed is closest to the command (the gait the policy should pick)."""
    if not speeds:
        return None
    return min(speeds, key=lambda k: abs(speeds[k] - command))


def rollout_segments(
    ev: dict[str, np.ndarray], cfg: AnalysisConfig, speeds: dict[str, float]
) -> list[GaitSegment]:
    """One segment per command plateau of an eval rollout, labelled by the nearest clip's gait."""
    dt = ev["dt"]
    stance = stance_from_force(ev["foot_contact_force"], cfg.contact_force_threshold)
    out = []
    for a, b, cmd in command_segments(ev["command"], dt, cfg.settle_time):
        cycles = gait_cycles(stance, dt, a, b, cfg.min_cycle_time, cfg.max_cycle_time)
        clip = nearest_clip(cmd, speeds)
        label = clip if clip is not None else f"command {cmd:.2f} m/s"
        out.append(GaitSegment(label, dt, ev["joint_pos"], stance, cycles, command=cmd))
    return out

"""Helpers for the analysis tests: real-format run folders and synthetic eval rollouts."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import yaml


def write_run(
    root: Path,
    name: str,
    config: dict,
    rows: dict[str, np.ndarray],
    status: str = "completed",
    eval_npz: dict | None = None,
) -> Path:
    """A run folder as the run store writes it: config.yaml, metrics.csv, meta.json (+ eval.npz)."""
    d = root / name
    d.mkdir(parents=True)
    # The resolved config names the run's own folder, as the trainer's output dir does.
    (d / "config.yaml").write_text(yaml.safe_dump({**config, "run_dir": str(d)}))
    cols = list(rows)
    n = len(rows[cols[0]])
    with (d / "metrics.csv").open("w") as fh:
        fh.write(",".join(cols) + "\n")
        for i in range(n):
            fh.write(",".join("" if np.isnan(rows[c][i]) else repr(float(rows[c][i])) for c in cols) + "\n")
    (d / "meta.json").write_text(json.dumps({"status": status, "git_commit": "0" * 40}))
    if eval_npz is not None:
        np.savez(d / "eval.npz", **eval_npz)
    return d


def config(algo: str, terrain: str = "flat", seed: int = 0, lr: float = 1e-3) -> dict:
    """A nested config like the resolved Hydra tree (only the keys the analysis reads)."""
    return {"algo": {"name": algo, "lr": lr}, "terrain": {"name": terrain}, "seed": seed}


def metric_rows(steps: np.ndarray, **metrics: np.ndarray) -> dict[str, np.ndarray]:
    """Rows with the trainer's columns step, env_steps (64 worlds), wall_time and the metrics."""
    steps = np.asarray(steps, float)
    return {"step": steps, "env_steps": steps * 64, "wall_time": steps * 0.01, **metrics}


def synthetic_rollout(
    period: int = 20, cycles: int = 6, dt: float = 0.03, command: np.ndarray | None = None, n_bodies: int = 2
) -> dict[str, np.ndarray]:
    """A rollout with a known gait: FL in stance for the first half of each period, trot pairing."""
    T = period * cycles
    t = np.arange(T)
    phase = (t % period) / period
    stance_fl = phase < 0.5
    # Trot: FL+RR together, FR+RL in anti-phase.
    stance = np.stack([stance_fl, ~stance_fl, ~stance_fl, stance_fl], axis=1)
    force = np.where(stance, 40.0, 0.2)
    joint = np.zeros((T, 12))
    for j in range(12):
        # Joint j swings with amplitude (j + 1) * 0.05 rad: ROM over a full cycle = 2 * amplitude.
        joint[:, j] = 0.3 + (j + 1) * 0.05 * np.sin(2 * np.pi * phase)
    if command is None:
        command = np.full(T, 0.8)
    body_pos = np.zeros((T, n_bodies, 3))
    body_pos[:, :, 0] = (t * dt * 0.8)[:, None]
    body_pos[:, :, 2] = 0.3
    body_quat = np.tile([1.0, 0.0, 0.0, 0.0], (T, n_bodies, 1))
    return {
        "dt": np.float64(dt),
        "time": t * dt,
        "command": command,
        "joint_pos": joint,
        "joint_vel": np.gradient(joint, dt, axis=0),
        "foot_contact_force": force,
        "foot_contact": stance,
        "foot_pos": np.zeros((T, 4, 3)),
        "base_pos": body_pos[:, 0],
        "base_quat": body_quat[:, 0],
        "base_lin_vel": np.tile([0.8, 0.0, 0.01], (T, 1)),
        "base_ang_vel": np.zeros((T, 3)),
        "task_reward": np.full(T, 0.5),
        "style_reward": np.full(T, 0.3),
        "disc_output": np.full(T, 0.1),
        "body_pos": body_pos,
        "body_quat": body_quat,
        "body_names": np.array(["base", "FL_hip"][:n_bodies]),
    }

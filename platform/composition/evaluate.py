"""Deterministic evaluation: mean episode return, and recorded Go2 rollouts (`eval.npz`)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import torch
from torchrl.envs.utils import ExplorationType, set_exploration_type

from ampbench.core.errors import UserError


@torch.no_grad()
def mean_episode_return(env, policy, episodes: int, max_steps: int) -> float:
    """Mean return of the first ``episodes`` episodes finished by the deterministic policy.

    Episodes still running after ``max_steps`` control steps count with their partial return.
    """
    n = env.batch_size.numel()
    returns: list[float] = []
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        td = env.reset()
        for _ in range(max_steps * math.ceil(episodes / n)):
            td = policy(td)
            out, td = env.step_and_maybe_reset(td)
            done = out["next", "done"].reshape(n)
            if done.any():  # evaluation is not the hot loop: a sync per step is fine here
                returns += out["next", "episode_reward"].reshape(n)[done].tolist()
            if len(returns) >= episodes:
                break
        else:
            returns += td["episode_reward"].reshape(n).tolist()[: episodes - len(returns)]
    return float(np.mean(returns[:episodes]))


def command_schedule(
    cfg, command_range: tuple[float, float], clip_speeds: list[float]
) -> list[tuple[float, float]]:
    """[(vx, seconds)]: the configured schedule, else each clip's speed in turn (walk, then trot)."""
    if cfg.eval.schedule:
        return [(float(v), float(s)) for v, s in cfg.eval.schedule]
    speeds = sorted(clip_speeds) if clip_speeds else [0.5 * (command_range[0] + command_range[1])]
    return [(v, cfg.eval.seconds_per_command) for v in speeds]


@torch.no_grad()
def record_rollout(env, policy, amp, schedule: list[tuple[float, float]]) -> dict[str, np.ndarray]:
    """Step world 0 through the command schedule, recording the quantities of eval.npz."""
    frames: dict[str, list] = {}
    dt = env.control_dt
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        td = env.reset()
        for vx, seconds in schedule:
            env.set_command(vx)
            for _ in range(int(round(seconds / dt))):
                td = policy(td)
                out, td = env.step_and_maybe_reset(td)
                _append_frame(frames, env, out, amp)
    rec = {k: np.stack(v) for k, v in frames.items()}
    rec["time"] = np.arange(len(rec["command"])) * dt
    rec["dt"] = np.asarray(dt)
    rec["body_names"] = np.asarray(env.body_names)
    return rec


def terrain_cell(cfg, terrain) -> tuple[int, int] | None:
    """(level, column) of the eval rollout (None on flat ground); a cell off the terrain is a UserError.

    eval.terrain_level defaults to the top level (the paper's wave figures are on its 3 cm waves),
    eval.terrain_column to 0 (the shortest waves; the paper does not name a wavelength).
    """
    level, column = cfg.eval.terrain_level, cfg.eval.terrain_column
    if terrain is None:
        for key, v in (("terrain_level", level), ("terrain_column", column)):
            if v not in (None, 0):
                raise UserError(f"eval.{key}={v}: the run trained on flat ground, which has only level 0")
        return None
    level = terrain.levels - 1 if level is None else level
    column = 0 if column is None else column
    if not 0 <= level < terrain.levels:
        raise UserError(f"eval.terrain_level={level}: the terrain has levels 0..{terrain.levels - 1}")
    if not 0 <= column < terrain.columns:
        raise UserError(f"eval.terrain_column={column}: the terrain has columns 0..{terrain.columns - 1}")
    return level, column


def _terrain_frame(env, base_xy: torch.Tensor) -> dict[str, float]:
    """Terrain parameters under world 0's base: amplitude A (m), wavelength (m), level, column (0 on flat)."""
    if env.terrain is None:
        return {"terrain_amplitude": 0.0, "terrain_wavelength": 0.0, "terrain_level": 0, "terrain_column": 0}
    amp, lam = env.terrain.params_at(base_xy)[0].tolist()
    level, column, _ = env.terrain.tile_of(base_xy)
    return {
        "terrain_amplitude": amp,
        "terrain_wavelength": lam,
        "terrain_level": int(level[0]),
        "terrain_column": int(column[0]),
    }


def _append_frame(frames: dict[str, list], env, out, amp) -> None:
    state = env.inspect()
    for k, v in _terrain_frame(env, state["base_pos"][:1, :2]).items():
        frames.setdefault(k, []).append(v)
    for k, v in state.items():
        frames.setdefault(k, []).append(v[0].detach().cpu().numpy())
    frames.setdefault("foot_contact", []).append((state["foot_contact_force"][0] > 1.0).cpu().numpy())
    frames.setdefault("task_reward", []).append(out["next", "reward"][0, 0].item())
    if amp is not None:
        s, s_next = out["amp_obs"][:1], out["next", "amp_obs"][:1]
        frames.setdefault("style_reward", []).append(amp.style_reward(s, s_next)[0].item())
        frames.setdefault("disc_output", []).append(amp.discriminate(s, s_next)[0].item())
    else:
        frames.setdefault("style_reward", []).append(np.nan)
        frames.setdefault("disc_output", []).append(np.nan)


def evaluate_run(run_dir: Path, out: Path | None = None, overrides: list[str] | tuple = ()) -> Path:
    """Load a run's last checkpoint and record a rollout of its policy into eval.npz.

    ``overrides``: ``eval.*`` settings of this rollout (e.g. eval.terrain_level=0).
    """
    from ampbench.composition.builders import build_run
    from ampbench.composition.launchers import compose_job
    from ampbench.core.runstore import RunStore, atomic_write_bytes, load_checked, load_learner_state

    store = RunStore(Path(run_dir))
    meta = store.meta()
    if not meta:
        raise UserError(f"no run at {run_dir}: meta.json is missing")
    bad = [o for o in overrides if not o.startswith("eval.")]
    if bad:
        raise UserError(f"ampbench eval takes eval.* overrides only, got {bad[0]!r}")
    # algo.num_envs and algo.replay_capacity: recorded by runs made before env.num_envs and
    # replay.capacity were those values' only keys; a rollout steps one world and fills no replay
    stored = [
        o
        for o in meta.get("overrides", [])
        if not o.startswith(("env.num_envs=", "backend.", "algo.num_envs=", "algo.replay_capacity="))
    ]
    # the one composition path (launchers), with the run's recorded overrides as they are
    cfg = compose_job(
        stored + ["env.num_envs=1", "env.randomization.enabled=false", *overrides], default_scale=False
    )
    if cfg.env.name != "go2":
        raise UserError(f"ampbench eval records Go2 rollouts; run {run_dir} trained env={cfg.env.name}")
    objs = build_run(cfg)
    # the policy and the discriminator only: the rest (replay, n-step window) is shaped by the
    # training run's num_envs, and evaluation steps a single world
    # a checkpoint of another structure (copied over, another algorithm): one line naming file and key
    ckpt = store.load_checkpoint()
    load_learner_state(objs.learner, ckpt, store.checkpoint_path, parts="actor")
    state = ckpt["learner"]
    if objs.amp is not None and "amp" in state:
        load_checked(objs.amp, state["amp"], store.checkpoint_path, "discriminator")
    speeds = [float(v) for v in objs.motion_lib.clip_speeds] if objs.motion_lib is not None else []
    schedule = command_schedule(cfg, objs.env.command_range, speeds)
    cell = terrain_cell(cfg, objs.env.terrain)
    if cell is not None:
        objs.env.set_terrain_cell(*cell)
    rec = record_rollout(objs.env, objs.learner.policy(), objs.amp, schedule)
    rec["terrain_name"] = np.asarray(cfg.terrain.name)
    rec["terrain_cell"] = np.asarray(cell if cell is not None else (0, 0))  # (level, column) it ran on
    out = Path(out) if out else store.path / "eval.npz"
    import io

    buf = io.BytesIO()
    np.savez_compressed(buf, **rec)
    atomic_write_bytes(out, buf.getvalue())
    return out

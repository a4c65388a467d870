"""Gymnasium environments as batched TorchRL envs (``env=gym env.id=...``), for validating learners."""

from __future__ import annotations

import gymnasium as gym
import torch
from torchrl.envs import DoubleToFloat, EnvBase, GymWrapper, TransformedEnv

from ampbench.envs.config import EnvConfig


def _make_single(env_id: str):
    """Factory for one gymnasium env with its registered time limit (truncation)."""
    return lambda: gym.make(env_id)


def make_gym_env(cfg: EnvConfig, num_envs: int, device: torch.device | str, seed: int) -> EnvBase:
    """A TorchRL env over ``num_envs`` copies of ``cfg.id``: batch ``[num_envs]``, float32 ``observation``."""
    # The vector env is synchronous (one process): on few cores, worker processes cost more than
    # they save for cheap classic-control / MuJoCo tasks. AutoresetMode.DISABLED lets TorchRL reset
    # only the finished sub-envs through step_and_maybe_reset, so the final observation of an
    # episode is kept in ("next", "observation") and truncated stays apart from terminated.
    # The registered time limit of the gymnasium id is used (env.max_episode_steps is Go2's).
    if not cfg.id:
        raise ValueError("env=gym needs env.id (a gymnasium id such as Pendulum-v1)")
    probe = gym.make(cfg.id)
    obs_space, act_space = probe.observation_space, probe.action_space
    probe.close()
    if not isinstance(obs_space, gym.spaces.Box) or not isinstance(act_space, gym.spaces.Box):
        raise NotImplementedError(f"{cfg.id}: only Box observation and action spaces are supported")
    vec = gym.vector.SyncVectorEnv(
        [_make_single(cfg.id)] * int(num_envs), autoreset_mode=gym.vector.AutoresetMode.DISABLED
    )
    env: EnvBase = GymWrapper(vec, device=device)
    if env.observation_spec["observation"].dtype == torch.float64:
        env = TransformedEnv(env, DoubleToFloat())  # MuJoCo tasks emit float64
    env.set_seed(int(seed))
    return env

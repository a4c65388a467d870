"""PPO learns gymnasium InvertedPendulum-v5 (mean deterministic eval return >= 900)."""

from __future__ import annotations

import time

import pytest
import torch
from torchrl.envs import RewardSum, StepCounter
from torchrl.envs.utils import ExplorationType, set_exploration_type

from ampbench.algorithms.config import MLPConfig, PPOConfig
from ampbench.algorithms.ppo import PPOLearner
from ampbench.envs.config import EnvConfig
from ampbench.envs.gym_env import make_gym_env

ENV = EnvConfig(name="gym", id="InvertedPendulum-v5")


def _env(num_envs: int, seed: int):
    """As the builder does: RewardSum and StepCounter appended to the gym env's own transforms."""
    env = make_gym_env(ENV, num_envs, "cpu", seed)
    env.append_transform(RewardSum())
    env.append_transform(StepCounter())
    return env


@torch.no_grad()
def evaluate(policy, env, max_steps: int = 1000) -> float:
    """Mean undiscounted return of the first episode of each env under the deterministic policy."""
    td = env.reset()
    n = env.batch_size[0]
    returns = torch.zeros(n)
    alive = torch.ones(n, dtype=torch.bool)
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        for _ in range(max_steps):
            policy(td)
            td, nxt = env.step_and_maybe_reset(td)
            returns += td["next", "reward"].reshape(n) * alive
            alive &= ~td["next", "done"].reshape(n)
            if not alive.any():
                break
            td = nxt
    return float(returns.mean())


@pytest.mark.slow
def test_ppo_inverted_pendulum_reaches_900(one_thread):
    torch.manual_seed(0)
    # Escontrela et al.'s PPO settings (24 steps, 5 epochs, 4 minibatches, clip 0.2, adaptive lr
    # 1e-3 / KL 0.01, gamma 0.99, lambda 0.95, entropy 0.01); smaller nets for 2 CPU cores
    cfg = PPOConfig(actor=MLPConfig([64, 64], "elu"), critic=MLPConfig([64, 64], "elu"))
    learner = PPOLearner(_env(8, seed=0), cfg, None, seed=0)
    eval_env = _env(4, seed=123)
    start, best, history = time.monotonic(), -1.0, []
    for it in range(1, 301):
        learner.iterate()
        if it % 25 == 0:
            best = max(best, evaluate(learner.policy(), eval_env))
            history.append((it * cfg.num_steps * 8, round(best, 1), round(time.monotonic() - start, 1)))
            print(history[-1], flush=True)
            if best >= 900:
                break
    print("env steps, best eval return, seconds:", history)
    assert best >= 900, history

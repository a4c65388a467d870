"""SAC learns Pendulum-v1: mean deterministic evaluation return >= -250 within 15k env steps."""

import time

import pytest
import torch
from torchrl.envs import Compose, RewardSum, StepCounter, TransformedEnv
from torchrl.envs.utils import ExplorationType, set_exploration_type

from ampbench.algorithms.config import MLPConfig, ReplayConfig, SACConfig
from ampbench.algorithms.sac import SACLearner
from ampbench.envs.config import EnvConfig
from ampbench.envs.gym_env import make_gym_env

PENDULUM = EnvConfig(name="gym", id="Pendulum-v1")


def _evaluate(policy, episodes: int = 10, seed: int = 1234) -> float:
    """Mean undiscounted return of full 200-step episodes under the deterministic policy."""
    env = make_gym_env(PENDULUM, episodes, "cpu", seed)
    td, total = env.reset(), torch.zeros(episodes)
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        for _ in range(200):
            out, td = env.step_and_maybe_reset(policy(td))
            total += out["next", "reward"].reshape(-1)
    return float(total.mean())


@pytest.mark.slow
def test_sac_pendulum_reaches_minus_250_within_15k_steps(one_thread):  # conftest: small networks, one thread
    num_envs = 4
    env = TransformedEnv(make_gym_env(PENDULUM, num_envs, "cpu", seed=0), Compose(RewardSum(), StepCounter()))
    cfg = SACConfig(
        actor=MLPConfig(hidden=[64, 64]),
        critic=MLPConfig(hidden=[64, 64]),
        batch_size=256,
        updates_per_step=4,
        warmup_steps=250,
        n_step=3,
        tau=0.01,
        gamma=0.99,
    )
    learner = SACLearner(env, cfg, ReplayConfig(capacity=20_000), None, seed=0)
    start, history = time.time(), []
    while learner.step * num_envs < 15_000:
        learner.iterate()
        if (learner.step * num_envs) % 2500 == 0:
            history.append((learner.step * num_envs, _evaluate(learner.policy()), time.time() - start))
            print("env steps, eval return, seconds:", history[-1])
            if history[-1][1] >= -250:
                break
    assert history[-1][1] >= -250, history

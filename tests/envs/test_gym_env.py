"""make_gym_env: batched gymnasium env through TorchRL, truncation kept apart from termination."""

import torch

from ampbench.envs.config import EnvConfig
from ampbench.envs.gym_env import make_gym_env


def test_pendulum_batched_truncation():
    env = make_gym_env(EnvConfig(name="gym", id="Pendulum-v1"), 3, "cpu", seed=0)
    assert env.batch_size == torch.Size([3])
    assert env.observation_spec["observation"].shape == (3, 3)
    assert env.action_spec.shape == (3, 1)
    td = env.reset()
    assert td["observation"].dtype == torch.float32
    for t in range(200):
        td["action"] = env.action_spec.rand()
        out, td = env.step_and_maybe_reset(td)
        if t < 199:
            assert not out["next", "done"].any()
    # Pendulum's 200-step limit: truncated, never terminated; the next root is a fresh reset
    assert out["next", "truncated"].all() and not out["next", "terminated"].any()
    assert not torch.allclose(out["next", "observation"], td["observation"])
    out, td = env.step_and_maybe_reset(td.set("action", env.action_spec.rand()))
    assert not out["next", "done"].any()


def test_mujoco_obs_is_float32_and_seeded():
    cfg = EnvConfig(name="gym", id="InvertedPendulum-v5")
    a = make_gym_env(cfg, 2, "cpu", seed=3).reset()["observation"]
    b = make_gym_env(cfg, 2, "cpu", seed=3).reset()["observation"]
    assert a.dtype == torch.float32 and a.shape == (2, 4)
    torch.testing.assert_close(a, b)

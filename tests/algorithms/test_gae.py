"""PPO's GAE: bootstraps through truncation, stops at termination (hand-computed)."""

from __future__ import annotations

import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torch import nn

from ampbench.algorithms.config import PPOConfig
from ampbench.algorithms.ppo import make_gae


def _rollout() -> TensorDict:
    """One env, 4 steps; V(s) = the observation itself.

    t=0: r=1, V=1, V'=2              ordinary step
    t=1: r=1, V=2, V'=10 truncated   (time limit: s_final has value 10, bootstrap it, cut the trace)
    t=2: r=1, V=3, V'=4  terminated  (no bootstrap)
    t=3: r=1, V=5, V'=6              rollout ends mid-episode (bootstrap)
    """

    def col(v, dt=torch.float32):
        return torch.tensor(v, dtype=dt).reshape(1, 4, 1)

    return TensorDict(
        {
            "observation": col([1.0, 2.0, 3.0, 5.0]),
            "next": {
                "observation": col([2.0, 10.0, 4.0, 6.0]),
                "reward": col([1.0, 1.0, 1.0, 1.0]),
                "done": col([False, True, True, False], torch.bool),
                "terminated": col([False, False, True, False], torch.bool),
                "truncated": col([False, True, False, False], torch.bool),
            },
        },
        batch_size=[1, 4],
    )


def test_gae_truncation_by_hand():
    critic = TensorDictModule(nn.Identity(), in_keys=["observation"], out_keys=["state_value"])
    gae = make_gae(PPOConfig(gamma=0.9, gae_lambda=0.8), critic)
    td = gae(_rollout())
    # deltas: 1 + .9*2 - 1 = 1.8;  1 + .9*10 - 2 = 8;  1 - 3 = -2;  1 + .9*6 - 5 = 1.4
    # A3 = 1.4, A2 = -2, A1 = 8 (trace cut at done), A0 = 1.8 + .9*.8*8 = 7.56
    expected_adv = torch.tensor([7.56, 8.0, -2.0, 1.4]).reshape(1, 4, 1)
    assert torch.allclose(td["advantage"], expected_adv, atol=1e-5)
    assert torch.allclose(td["value_target"], expected_adv + td["observation"], atol=1e-5)


def test_gae_without_truncation_signal_would_differ():
    """The same data with the truncation read as a termination gives A1 = 1 - 2 = -1: the test can fail."""
    critic = TensorDictModule(nn.Identity(), in_keys=["observation"], out_keys=["state_value"])
    gae = make_gae(PPOConfig(gamma=0.9, gae_lambda=0.8), critic)
    td = _rollout()
    td["next", "terminated"] = td["next", "done"].clone()
    td = gae(td)
    assert torch.allclose(td["advantage"][0, :2, 0], torch.tensor([1.8 + 0.72 * -1.0, -1.0]), atol=1e-5)

"""n-step window: returns, horizons and bootstrap flags against hand-computed values."""

import pytest
import torch
from tensordict import TensorDict
from torchrl.objectives.value import TD0Estimator

from ampbench.algorithms.nstep import NStepWindow, nstep_return


def _step(t, r, done, term, amp=None):
    """Two envs; env 0 follows the scripted episode, env 1 never ends (reward 1 every step)."""
    td = TensorDict(
        {
            "observation": torch.tensor([[float(t)], [100.0 + t]]),
            "action": torch.tensor([[t * 0.1], [0.0]]),
            "reward": torch.tensor([r, 1.0]),
            "done": torch.tensor([done, False]),
            "terminated": torch.tensor([term, False]),
            "next_observation": torch.tensor([[t + 0.5], [100.0 + t + 1]]),
        },
        [2],
    )
    if amp is not None:
        td["amp"] = torch.tensor([[amp], [0.0]])
    return td


def test_nstep_truncation_vs_termination_by_hand():
    g = 0.5
    w = NStepWindow(3, g, 2, "cpu")
    # env 0: rewards 1, 2 (truncated at t=1), then a new episode: 4, 8 (terminated at t=3), 16, 32
    script = [
        (1.0, False, False),
        (2.0, True, False),
        (4.0, False, False),
        (8.0, True, True),
        (16.0, False, False),
        (32.0, False, False),
    ]
    outs = [w.push(_step(t, *s)) for t, s in enumerate(script)]
    assert outs[0] is None and outs[1] is None
    o2, o3, o4, o5 = outs[2:]
    # start t=0: r0 + g r1 = 2.0, horizon 2, next obs = final obs of t=1 (1.5), truncated -> bootstrap
    assert o2["observation"][0].item() == 0.0
    assert o2["next", "reward"][0].item() == pytest.approx(1 + g * 2)
    assert o2["steps_to_next_obs"][0].item() == 2
    assert o2["next", "observation"][0].item() == 1.5
    assert not o2["next", "terminated"][0] and o2["next", "truncated"][0] and o2["next", "done"][0]
    # start t=1: the truncated step alone
    assert o3["next", "reward"][0].item() == pytest.approx(2.0) and o3["steps_to_next_obs"][0].item() == 1
    # start t=2: 4 + g 8, terminated at t=3 -> no bootstrap
    assert o4["next", "reward"][0].item() == pytest.approx(4 + g * 8)
    assert o4["steps_to_next_obs"][0].item() == 2 and o4["next", "terminated"][0]
    assert o4["next", "observation"][0].item() == 3.5
    # start t=3: single terminal step
    assert o5["next", "reward"][0].item() == pytest.approx(8.0) and o5["next", "terminated"][0]
    # env 1 never ends: full 3-step horizon 1 + g + g^2, next obs 3 steps later
    assert o5["next", "reward"][1].item() == pytest.approx(1 + g + g * g)
    assert o5["steps_to_next_obs"][1].item() == 3 and o5["next", "observation"][1].item() == 100 + 6
    assert not o5["next", "done"][1]


def test_td0_target_uses_gamma_pow_k_and_stops_at_termination():
    """TorchRL's TD(0) estimator on the window's output: r + gamma^k V(s') (1 - terminated)."""
    g = 0.5
    w = NStepWindow(3, g, 2, "cpu")
    script = [(1.0, False, False), (2.0, True, False), (4.0, False, False), (8.0, True, True)]
    outs = [w.push(_step(t, *s)) for t, s in enumerate(script)]
    batch = torch.stack([outs[2], outs[3]])  # [2 windows, 2 envs]
    est = TD0Estimator(gamma=g, value_network=None)
    v_next = torch.full((2, 2, 1), 10.0)
    target = est.value_estimate(batch, next_value=v_next).squeeze(-1)
    # window 2 env 0 (truncated, k=2): 2.0 + 0.25 * 10; window 3 env 0 (k=1): 2 + 0.5 * 10;
    # env 1 (k=3): 1.75 + 0.125 * 10
    expected = torch.tensor([[2.0 + 2.5, 1.75 + 1.25], [2.0 + 5.0, 1.75 + 1.25]])
    torch.testing.assert_close(target, expected)
    # terminated start t=2 (k=2): 4 + 0.5*8 with no bootstrap
    o4 = w.push(_step(4, 16.0, False, False))
    t4 = est.value_estimate(o4, next_value=torch.full((2, 1), 10.0)).squeeze(-1)
    assert t4[0].item() == pytest.approx(8.0)


def test_sequence_fields_and_recomputed_return():
    g = 0.9
    w = NStepWindow(3, g, 2, "cpu", keep_sequence=("amp", "reward"))
    script = [(1.0, False, False, 0.1), (2.0, True, True, 0.2), (4.0, False, False, 0.3)]
    out = [w.push(_step(t, *s)) for t, s in enumerate(script)][-1]
    torch.testing.assert_close(out["amp"][0], torch.tensor([0.1]))  # oldest step's value
    torch.testing.assert_close(out["amp_seq"][0].flatten(), torch.tensor([0.1, 0.2, 0.3]))
    torch.testing.assert_close(out["alive_seq"][0], torch.tensor([1.0, 1.0, 0.0]))
    again = nstep_return(out["reward_seq"], out["alive_seq"], g)
    torch.testing.assert_close(again, out["next", "reward"].squeeze(-1))
    assert again[0].item() == pytest.approx(1 + 0.9 * 2)


def test_state_dict_round_trip():
    w = NStepWindow(2, 0.9, 2, "cpu")
    w.push(_step(0, 1.0, False, False))
    w2 = NStepWindow(2, 0.9, 2, "cpu")
    w2.load_state_dict(w.state_dict())
    a, b = w.push(_step(1, 2.0, False, False)), w2.push(_step(1, 2.0, False, False))
    assert (a == b).all()

"""The learner skeleton in algorithms/base.py that SAC, PPO and the TD3 example share."""

from __future__ import annotations

from types import SimpleNamespace

import pytest
import torch
from tensordict import TensorDict
from torchrl.data import Bounded, Unbounded

from ampbench.algorithms.base import (
    MetricAccumulator,
    UpdateGraphs,
    action_bounds,
    check_parts,
    record_env_signals,
)


class _SpecEnv:
    """Just what action_bounds reads: an action spec and a device."""

    def __init__(self, spec, device="cpu") -> None:
        self.action_spec, self.device = spec, torch.device(device)


def test_action_bounds_per_dimension_of_a_batched_box():
    spec = Bounded(
        torch.tensor([-1.0, -2.0, 0.0]).expand(4, 3),
        torch.tensor([1.0, 2.0, 0.5]).expand(4, 3),
        shape=(4, 3),
        dtype=torch.float64,
    )
    low, high = action_bounds(_SpecEnv(spec), torch.device("cpu"))
    assert low.dtype == high.dtype == torch.float32 and low.shape == (3,)
    assert low.tolist() == [-1.0, -2.0, 0.0] and high.tolist() == [1.0, 2.0, 0.5]


def test_action_bounds_without_a_box_are_infinite():
    no_box = SimpleNamespace(shape=torch.Size([2]))  # a spec without .space
    low, high = action_bounds(_SpecEnv(no_box), torch.device("cpu"))
    assert torch.isinf(low).all() and (low < 0).all() and torch.isinf(high).all() and (high > 0).all()
    # an unbounded spec has a box at the float32 limits: those are its bounds
    low, high = action_bounds(_SpecEnv(Unbounded(shape=(2,))), torch.device("cpu"))
    assert high.tolist() == [torch.finfo(torch.float32).max] * 2


def test_env_signals_average_over_the_episodes_that_ended():
    # a rollout's "next" [2 worlds, 3 steps, 1]: world 0 ends an episode at step 1 (return 5, length 2),
    # world 1 at steps 0 and 2 (returns 1 and 3, lengths 1 and 2)
    done = torch.tensor([[0, 1, 0], [1, 0, 1]], dtype=torch.bool).unsqueeze(-1)
    ret = torch.tensor([[2.0, 5.0, 1.0], [1.0, 2.0, 3.0]]).unsqueeze(-1)
    length = torch.tensor([[1, 2, 1], [1, 1, 2]]).unsqueeze(-1)
    nxt = TensorDict(
        done=done,
        episode_reward=ret,
        step_count=length,
        tracking_ratio=torch.full((2, 3), 0.5),
        reward_terms=TensorDict(lin_vel=torch.arange(6.0).view(2, 3), batch_size=[2, 3]),
        batch_size=[2, 3],
    )
    m = MetricAccumulator()
    record_env_signals(m, nxt)
    row = m.pop()
    assert row == pytest.approx(
        {"episode_return": 3.0, "episode_length": 5 / 3, "rew_lin_vel": 2.5, "tracking_ratio": 0.5}
    )
    assert m.last_counts["episode_return"] == 3.0


def test_env_signals_of_a_step_without_ended_episodes_leave_no_return():
    no_done = torch.zeros(4, 1, dtype=torch.bool)
    nxt = TensorDict(done=no_done, episode_reward=torch.ones(4, 1), batch_size=[4])
    m = MetricAccumulator()
    record_env_signals(m, nxt)
    assert m.pop() == {}  # zero count: omitted, not 0 or NaN
    record_env_signals(m, TensorDict(done=torch.zeros(4, 1, dtype=torch.bool), batch_size=[4]))
    assert m.pop() == {}  # an env that emits no episode signals


def test_add_outputs_keeps_values_after_the_outputs_are_overwritten():
    out = {"a": torch.tensor(1.0), "b": torch.tensor([2.0]), "c": torch.tensor(9.0)}
    m = MetricAccumulator()
    m.add_outputs(out, ("a", "b"))
    out["a"].fill_(-100.0)  # a graph replay writes into the same output tensors
    out["b"].fill_(-100.0)
    m.add_outputs({"a": torch.tensor(3.0), "b": torch.tensor(4.0)}, ["a", "b"])
    assert m.pop() == {"a": 2.0, "b": 3.0}


def test_check_parts_names_the_bad_value():
    check_parts("all")
    check_parts("actor")
    with pytest.raises(ValueError, match="'critic'"):
        check_parts("critic")


def test_update_graphs_off_run_eagerly_and_report_nothing():
    calls = []
    graphs = UpdateGraphs(
        lambda b, disc: calls.append(disc) or {"x": b["x"] + disc}, False, ("plain", "disc")
    )
    td = TensorDict(x=torch.tensor(1.0), batch_size=[])
    assert graphs[True](td)["x"] == 2.0 and graphs[False](td)["x"] == 1.0
    assert calls == [True, False] and graphs.report() == {}

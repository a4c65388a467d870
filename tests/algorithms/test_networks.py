"""Shared networks: MLP shapes, running normaliser statistics, std floors, warm-start widening."""

import types

import pytest
import torch
from tensordict import TensorDict
from torchrl.envs.utils import ExplorationType, set_exploration_type

from ampbench.algorithms.config import MLPConfig
from ampbench.algorithms.networks import (
    GaussianHead,
    RunningNorm,
    action_std_floor,
    build_mlp,
    load_widened,
    make_qvalue,
    make_sac_actor,
    mlp_with_input_grad,
    policy_with_norm,
)


def test_build_mlp_layers():
    mlp = build_mlp(5, 3, MLPConfig(hidden=[8, 4], activation="elu", layer_norm=True))
    kinds = [type(m).__name__ for m in mlp]
    assert kinds == ["Linear", "LayerNorm", "ELU", "Linear", "LayerNorm", "ELU", "Linear"]
    assert mlp(torch.zeros(2, 5)).shape == (2, 3)
    with pytest.raises(ValueError, match="activation"):
        build_mlp(1, 1, MLPConfig(activation="swish2"))


def test_running_norm_matches_batch_statistics():
    torch.manual_seed(0)
    data = torch.randn(300, 4) * torch.tensor([1.0, 2.0, 0.001, 5.0]) + 3.0
    norm = RunningNorm(4, min_std=0.01)
    for chunk in data.split([7, 100, 193]):
        norm.update(chunk)
    assert float(norm.count) == 300
    torch.testing.assert_close(norm.mean, data.mean(0), rtol=1e-5, atol=1e-5)
    torch.testing.assert_close(norm.var, data.var(0, unbiased=False), rtol=1e-4, atol=1e-6)
    # the third feature's std 0.001 is floored at 0.01
    assert norm.std[2] == pytest.approx(0.01)
    x = torch.tensor([[4.0, 3.0, 3.0, 3.0]])
    expected = (x - data.mean(0)) / data.std(0, unbiased=False).clamp_min(0.01)
    torch.testing.assert_close(norm(x), expected.clamp(-10, 10), rtol=1e-4, atol=1e-4)
    assert set(norm.state_dict()) == {"mean", "var", "count"}


def test_std_floor_from_env_metadata_and_default():
    go2_like = types.SimpleNamespace(
        device=torch.device("cpu"),
        action_joint_range=torch.tensor([4.0, 8.0, 6.0, 4.0]),
        action_joint_type=torch.tensor([0, 1, 2, 0]),
    )
    floor = action_std_floor(go2_like, [0.05, 0.02, 0.05], 4)
    torch.testing.assert_close(floor, torch.tensor([0.2, 0.16, 0.3, 0.2]))
    plain = types.SimpleNamespace(device=torch.device("cpu"))
    torch.testing.assert_close(action_std_floor(plain, [0.1], 3), torch.full((3,), 0.2))
    with pytest.raises(ValueError, match="joint type"):
        action_std_floor(go2_like, [0.1, 0.1], 4)


def test_gaussian_head_floor_and_max():
    head = GaussianHead(2, torch.tensor([0.5, 0.0]), max_std=1.0)
    loc, scale = head(torch.tensor([[1.0, 2.0, -20.0, 20.0]]))
    torch.testing.assert_close(loc, torch.tensor([[1.0, 2.0]]))
    # softplus(-20) ~ 2e-9 -> floored at 0.5; softplus(20) = 20 -> capped at 1.0
    torch.testing.assert_close(scale, torch.tensor([[0.5, 1.0]]))
    ppo = GaussianHead(2, torch.tensor([0.3, 0.0]), state_dependent=False, init_std=0.2)
    _, s = ppo(torch.zeros(3, 2))
    torch.testing.assert_close(s, torch.tensor([[0.3, 0.2]] * 3))


def test_sac_actor_bounds_and_deterministic_policy():
    torch.manual_seed(0)
    low, high = -2.0 * torch.ones(1), 2.0 * torch.ones(1)
    actor = make_sac_actor(3, 1, MLPConfig(hidden=[16]), torch.zeros(1), 1.0, low, high)
    norm = RunningNorm(3)
    policy = policy_with_norm(norm, actor)
    td = TensorDict({"observation": torch.randn(64, 3) * 10}, [64])
    policy(td)
    assert td["action"].abs().max() <= 2.0
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        a1 = policy(td.clone())["action"]
        a2 = policy(td.clone())["action"]
    torch.testing.assert_close(a1, a2)
    q = make_qvalue(3, 1, MLPConfig(hidden=[16]))
    assert q(td)["state_action_value"].shape == (64, 1)


def test_load_widened_zero_new_columns():
    torch.manual_seed(0)
    small = torch.nn.Sequential(RunningNorm(3), build_mlp(3, 2, MLPConfig(hidden=[4])))
    small[0].update(torch.randn(10, 3) + 5)
    wide = torch.nn.Sequential(RunningNorm(5), build_mlp(5, 2, MLPConfig(hidden=[4])))
    load_widened(wide, small.state_dict())
    torch.testing.assert_close(wide[1][0].weight[:, :3], small[1][0].weight)
    assert torch.all(wide[1][0].weight[:, 3:] == 0)
    torch.testing.assert_close(wide[0].mean[:3], small[0].mean)
    torch.testing.assert_close(wide[0].mean[3:], torch.zeros(2))
    # the new inputs have no effect on the output; the old ones act as before
    x = torch.randn(6, 3)
    x_wide = torch.cat((x, torch.randn(6, 2) * 100), -1)
    torch.testing.assert_close(wide[1](x_wide), small[1](x))
    with pytest.raises(ValueError, match="shape"):
        load_widened(small, wide.state_dict())


def _tanh_normal_log_prob_by_hand(x, loc, scale):
    """log N(x; loc, scale) - log(1 - tanh(x)^2), summed over the last dim (stable form of the Jacobian)."""
    import math

    normal = -0.5 * ((x - loc) / scale) ** 2 - torch.log(scale) - 0.5 * math.log(2 * math.pi)
    log_det = 2 * (math.log(2.0) - x - torch.nn.functional.softplus(-2 * x))
    return (normal - log_det).sum(-1)


@pytest.mark.parametrize("bound", [1.0, 2.0])  # 2: TanhNormal adds an affine map to [-2, 2]
def test_exact_score_tanh_normal_scores_saturated_samples_by_their_preimage(bound):
    import math
    from ampbench.algorithms.networks import ExactScoreTanhNormal

    torch.manual_seed(0)
    loc = torch.tensor([[20.0, -20.0, 0.3]], requires_grad=True)  # two saturated dimensions
    scale = torch.tensor([[0.1, 0.1, 0.5]])
    dist = ExactScoreTanhNormal(loc, scale, low=-bound * torch.ones(3), high=bound * torch.ones(3))
    a = dist.rsample()
    x = dist._chain[0]
    torch.testing.assert_close(a, bound * torch.tanh(x))
    lp = dist.log_prob(a)
    by_hand = _tanh_normal_log_prob_by_hand(x, loc, scale) - 3 * math.log(bound)
    torch.testing.assert_close(lp, by_hand, rtol=1e-4, atol=1e-3)
    naive = dist.log_prob(a.clone())  # the inverse-tanh path: wrong by orders of magnitude here
    assert (naive - lp).abs().item() > 100
    lp.sum().backward()
    assert torch.isfinite(loc.grad).all()


def test_exact_score_tanh_normal_matches_the_inverse_path_away_from_saturation():
    from ampbench.algorithms.networks import ExactScoreTanhNormal

    torch.manual_seed(1)
    loc, scale = torch.randn(64, 4) * 0.5, torch.rand(64, 4) * 0.5 + 0.1
    dist = ExactScoreTanhNormal(loc, scale, low=-torch.ones(4), high=torch.ones(4))
    a = dist.rsample()
    torch.testing.assert_close(dist.log_prob(a), dist.log_prob(a.clone()), rtol=1e-4, atol=1e-4)


@pytest.mark.parametrize("activation", ["relu", "elu", "tanh", "silu", "gelu"])
def test_written_out_input_gradient_matches_autograd(activation):
    """Value, input gradient and the penalty's parameter gradients = autograd's double backward."""
    torch.manual_seed(0)
    mlp = build_mlp(6, 1, MLPConfig(hidden=[16, 8], activation=activation)).double()
    x = torch.randn(50, 6, dtype=torch.double, requires_grad=True)
    out, grad = mlp_with_input_grad(list(mlp), x)
    (ref,) = torch.autograd.grad(mlp(x).sum(), x, create_graph=True)
    torch.testing.assert_close(out, mlp(x).squeeze(-1))
    torch.testing.assert_close(grad, ref)
    params = list(mlp.parameters())
    mine = torch.autograd.grad(grad.square().sum(), params, allow_unused=True)
    theirs = torch.autograd.grad(ref.square().sum(), params, allow_unused=True)
    zero = torch.zeros_like
    for p, a, b in zip(params, mine, theirs):  # None: not reached (the output bias; ReLU's biases)
        torch.testing.assert_close(zero(p) if a is None else a, zero(p) if b is None else b)


def test_written_out_input_gradient_rejects_layer_norm_and_wide_outputs():
    with pytest.raises(ValueError, match="LayerNorm"):
        mlp_with_input_grad(list(build_mlp(3, 1, MLPConfig(hidden=[4], layer_norm=True))), torch.zeros(2, 3))
    with pytest.raises(ValueError, match="one output"):
        mlp_with_input_grad(list(build_mlp(3, 2, MLPConfig(hidden=[4]))), torch.zeros(2, 3))

"""Paper author's learner options (algorithms/amp_author.py, SAC's collect-then-update schedule) by hand."""

from __future__ import annotations

import math

import pytest
import torch
from torchrl.envs import CatTensors, Compose, RewardSum, StepCounter, TransformedEnv

from ampbench.algorithms import amp_author as AA
from ampbench.algorithms.amp import AMPComponent
from ampbench.algorithms.config import AMPConfig, MLPConfig, ReplayConfig, SACConfig
from ampbench.algorithms.sac import SACLearner
from ampbench.envs.config import EnvConfig
from ampbench.envs.gym_env import make_gym_env
from tests.algorithms._amp_fixtures import (
    EXPERT_S,
    EXPERT_S_NEXT,
    POLICY_S,
    POLICY_S_NEXT,
    hand_discriminator,
)

EXPERT = (EXPERT_S, EXPERT_S_NEXT)
POLICY = (POLICY_S, POLICY_S_NEXT)


def softplus(x):
    return math.log1p(math.exp(x))


def tiny(**kw) -> AMPComponent:
    """D = 0.5 relu(x + 2 x' + 0.5) - 0.25 on x = (s - 1) / 2: expert D = (0.5, 4), policy D = (1, -0.25).

    Input gradients (normalised inputs): 0.5 (1, 2) where the ReLU is active, so ||grad||^2 = 1.25 on
    both expert pairs and the first policy pair, 0 on the second policy pair.
    """
    return hand_discriminator(grad_penalty=10.0, **kw)


def test_bce_loss_penalty_on_both_sides_and_head_reg():
    out = tiny(loss="bce", penalty_on="both", head_reg=0.05).loss(*POLICY)
    bce_e = (softplus(-0.5) + softplus(-4.0)) / 2  # BCE(D_e, 1) on logits
    bce_p = (softplus(1.0) + softplus(-0.25)) / 2  # BCE(D_p, 0)
    assert out["loss_amp"].item() == pytest.approx(0.5 * (bce_e + bce_p), rel=1e-5)
    assert out["grad_penalty"].item() == pytest.approx(0.5 * (1.25 + 0.625))  # 0.5 (E_e + E_p)
    assert out["loss_grad"].item() == pytest.approx(10.0 * 0.9375)
    assert out["loss_head"].item() == pytest.approx(0.05 * 0.25)


def test_lsgan_loss_expert_penalty():
    out = tiny(loss="lsgan").loss(*POLICY)
    assert out["loss_amp"].item() == pytest.approx(0.5 * (4.625 + 2.28125))
    assert out["grad_penalty"].item() == pytest.approx(1.25)
    assert "loss_head" not in out.keys()


def test_lessa_with_penalty_on_both():
    out = tiny(penalty_on="both").loss(*POLICY)
    assert out["loss_amp"].item() == pytest.approx(6.90625)  # unchanged LSQ part
    assert out["grad_penalty"].item() == pytest.approx(0.5 * 0.9375)  # the paper's 1/2 kept


def test_bce_style_reward():
    torch.testing.assert_close(
        AA.bce_style_reward(torch.tensor([1.0, 20.0])), torch.tensor([softplus(1.0), -math.log(1e-4)])
    )
    amp = tiny(loss="bce", reward_coef=1.0)
    torch.testing.assert_close(amp.style_reward(*POLICY), torch.tensor([softplus(1.0), softplus(-0.25)]))
    lsq = tiny(loss="lsgan", reward_coef=1.0)  # the least-squares score: max(0, 1 - 0.25 (D - 1)^2)
    torch.testing.assert_close(lsq.style_reward(*POLICY), torch.tensor([1.0, 1.0 - 0.25 * 1.5625]))


def test_task_reward_zscore_sigmoid_running_stats():
    t = AA.TaskRewardTransform()
    got = t(torch.tensor([1.0, 2.0, 3.0]))
    sd = math.sqrt(2 / 3 + 1e-4)
    want = [1 / (1 + math.exp(-(r - 2) / sd)) for r in (1.0, 2.0, 3.0)]
    torch.testing.assert_close(got, torch.tensor(want))
    got = t(torch.tensor([10.0]))  # stats over 1, 2, 3, 10: mean 4, var 12.5
    assert got.item() == pytest.approx(1 / (1 + math.exp(-6 / math.sqrt(12.5 + 1e-4))), rel=1e-6)
    clip = AA.TaskRewardTransform()(torch.tensor([0.0] * 99 + [1000.0]))
    assert clip[-1].item() == pytest.approx(1 / (1 + math.exp(-5.0)), rel=1e-6)  # z clipped at 5


def test_mix_with_task_transform():
    amp = tiny(task_reward_transform="zscore_sigmoid", style_weight=0.4, task_weight=0.6)
    mixed = amp.mix(torch.tensor([1.0, 3.0]), torch.tensor([2.0, 0.0]))
    s = 1 / (1 + math.exp(-1 / math.sqrt(1 + 1e-4)))
    torch.testing.assert_close(mixed, torch.tensor([0.4 * 2 + 0.6 * (1 - s), 0.6 * s]))


def test_bad_amp_option_values_are_refused():
    for kw, key in (
        (dict(loss="wgan"), "amp.loss"),
        (dict(penalty_on="policy"), "amp.penalty_on"),
        (dict(loss="escontrela", penalty_on="both"), "amp.penalty_on"),
        (dict(task_reward_transform="rank"), "amp.task_reward_transform"),
    ):
        with pytest.raises(ValueError, match=key):
            tiny(**kw)


def _pendulum(n=2):
    env = TransformedEnv(
        make_gym_env(EnvConfig(name="gym", id="Pendulum-v1"), n, "cpu", 0),
        Compose(RewardSum(), StepCounter()),
    )
    env.append_transform(CatTensors(in_keys=["observation"], out_key="amp_obs", del_keys=False))
    return env


def test_collect_then_update_schedule():
    small = MLPConfig(hidden=[16])
    cfg = SACConfig(
        actor=small, critic=small, batch_size=8, warmup_steps=0, collect_steps=3, updates_per_collect=2
    )
    learner = SACLearner(_pendulum(), cfg, ReplayConfig(capacity=100), None, seed=0)
    assert learner.steps_per_iteration == 3
    learner.iterate()
    assert (learner.step, learner.updates, len(learner.replay)) == (
        3,
        2,
        6,
    )  # 3 steps x 2 envs, then 2 updates
    learner.iterate()
    assert (learner.step, learner.updates) == (6, 4)
    with pytest.raises(ValueError, match="collect_steps"):
        SACLearner(_pendulum(), SACConfig(actor=small, critic=small, collect_steps=0), ReplayConfig(), None)


def test_sac_adds_head_reg_to_the_total():
    small = MLPConfig(hidden=[16])
    amp_cfg = AMPConfig(
        enabled=True,
        discriminator=MLPConfig(hidden=[8]),
        loss="bce",
        head_reg=0.05,
        batch_size=8,
        updates_per_iteration=1,
        lambda_amp=0.05,
        lambda_grad=0.25,
    )
    gen = torch.Generator().manual_seed(0)
    amp = AMPComponent(
        3, amp_cfg, lambda n: (torch.randn(n, 3, generator=gen), torch.randn(n, 3, generator=gen)), "cpu"
    )
    cfg = SACConfig(actor=small, critic=small, batch_size=8, warmup_steps=0, amp=amp_cfg)
    learner = SACLearner(_pendulum(), cfg, ReplayConfig(capacity=100), amp, seed=0)
    for _ in range(5):
        learner.collect()
        learner.step += 1
    batch = next(iter(learner.replay.sample_batches(1)))
    out = learner._losses(learner.prepare(batch), True)
    want = (
        out["loss_qvalue"]
        + out["loss_actor"]
        + out["loss_alpha"]
        + 0.05 * out["loss_amp"]
        + 0.25 * (out["loss_grad"] / amp_cfg.grad_penalty)
        + out["loss_head"]
    )
    torch.testing.assert_close(out["total"], want)
    assert out["loss_head"].item() == pytest.approx(0.05 * amp.head.weight.square().sum().item())


def test_leaky_relu_input_gradient_matches_autograd():
    from ampbench.algorithms.networks import build_mlp, mlp_with_input_grad

    torch.manual_seed(0)
    mlp = build_mlp(4, 1, MLPConfig(hidden=[8, 8], activation="leaky_relu"))
    x = torch.randn(16, 4, requires_grad=True)
    out, grad = mlp_with_input_grad(list(mlp), x)
    (want,) = torch.autograd.grad(mlp(x).sum(), x)
    torch.testing.assert_close(grad, want)

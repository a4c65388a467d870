"""AMP component: loss, gradient penalty, style reward and mix against hand-computed values."""

from __future__ import annotations

import re

import pytest
import torch

from ampbench.algorithms.amp import AMPComponent
from ampbench.algorithms.config import AMPConfig, MLPConfig

from tests.algorithms._amp_fixtures import (
    EXPERT_S,
    EXPERT_S_NEXT,
    POLICY_S,
    POLICY_S_NEXT,
    hand_discriminator,
)


def _tiny(grad_penalty: float = 10.0, reward_coef: float = 2.0) -> AMPComponent:
    """The hand-set discriminator (tests/algorithms/_amp_fixtures.py) with the paper's 0.6/0.4 mix."""
    return hand_discriminator(
        grad_penalty=grad_penalty, reward_coef=reward_coef, style_weight=0.6, task_weight=0.4
    )


def test_discriminator_output_by_hand():
    amp = _tiny()
    # expert: x = (1, 0) -> 0.5 * 1.5 - 0.25 = 0.5;  x = (2, 3) -> 0.5 * 8.5 - 0.25 = 4.0
    assert torch.allclose(amp.discriminate(EXPERT_S, EXPERT_S_NEXT), torch.tensor([0.5, 4.0]))
    # policy: x = (0, 1) -> 1.0;  x = (-1, 0) -> relu(-0.5) = 0 -> -0.25
    assert torch.allclose(amp.discriminate(POLICY_S, POLICY_S_NEXT), torch.tensor([1.0, -0.25]))


def test_loss_and_gradient_penalty_by_hand():
    amp = _tiny(grad_penalty=10.0)
    out = amp.loss(POLICY_S, POLICY_S_NEXT)
    # E_e[(D - 1)^2] = (0.25 + 9) / 2 = 4.625;  E_p[(D + 1)^2] = (4 + 0.5625) / 2 = 2.28125
    assert out["loss_amp"].item() == pytest.approx(6.90625)
    # dD/dx = 0.5 * (1, 2) on both expert pairs (ReLU active): ||g||^2 = 1.25; w/2 * 1.25 = 6.25
    assert out["loss_grad"].item() == pytest.approx(6.25)
    assert out["d_expert"].item() == pytest.approx(2.25)
    assert out["d_policy"].item() == pytest.approx(0.375)


def test_escontrela_loss_by_hand():
    """0.5 (E_e[(D - 1)^2] + E_p[(D + 1)^2]) + 10 E_e||grad D||^2, the penalty on the raw expert pairs."""
    expert = (torch.tensor([[3.0], [0.0]]), torch.tensor([[1.0], [0.0]]))
    amp = _tiny(grad_penalty=10.0)
    amp.cfg.loss = "escontrela"
    out = amp.loss(POLICY_S, POLICY_S_NEXT, expert=expert)
    # normalised expert x = (1, 0) -> D = 0.5; x = (-0.5, -0.5) -> relu(-1) = 0 -> D = -0.25
    # E_e[(D - 1)^2] = (0.25 + 1.5625) / 2 = 0.90625; E_p[(D + 1)^2] = 2.28125 (as above); half the sum
    assert out["loss_amp"].item() == pytest.approx(0.5 * (0.90625 + 2.28125))
    # raw pairs (3, 1) and (0, 0): 3 + 2 + 0.5 > 0 and 0.5 > 0, ReLU active on both: ||0.5 (1, 2)||^2 = 1.25
    assert out["loss_grad"].item() == pytest.approx(10.0 * 1.25)
    assert out["d_expert"].item() == pytest.approx(0.125)
    # today's form on the same batch: full LSQ, penalty w/2 on normalised inputs
    # (the second pair's ReLU is off)
    lessa = _tiny(grad_penalty=10.0).loss(POLICY_S, POLICY_S_NEXT, expert=expert)
    assert lessa["loss_amp"].item() == pytest.approx(0.90625 + 2.28125)
    assert lessa["loss_grad"].item() == pytest.approx(5.0 * (1.25 + 0.0) / 2)


def test_escontrela_loss_compiles_and_matches_eager():
    amp, data = _random_amp()
    amp.cfg.loss = "escontrela"
    eager = _loss_and_grads(amp, data)
    amp._explicit_grad = False  # autograd's double backward agrees with the written-out gradient
    for k, v in _loss_and_grads(amp, data).items():
        torch.testing.assert_close(eager.get(k, torch.zeros_like(v)), v, rtol=1e-5, atol=1e-6)
    amp._explicit_grad = True
    amp.compile_loss(backend="aot_eager")
    for k, v in _loss_and_grads(amp, data).items():
        torch.testing.assert_close(v, eager[k], rtol=1e-5, atol=1e-6)


def test_unknown_loss_form_is_refused():
    with pytest.raises(ValueError, match="amp.loss must be lessa | escontrela, got 'wgan'"):
        AMPComponent(1, AMPConfig(loss="wgan"), lambda n: (EXPERT_S[:n], EXPERT_S_NEXT[:n]), "cpu")


def test_input_noise_shifts_the_losss_inputs_only(monkeypatch):
    amp = _tiny(grad_penalty=10.0)
    amp.cfg.input_noise = 0.5
    clean_d_policy = _tiny().loss(POLICY_S, POLICY_S_NEXT)["d_policy"]  # noise-free reference
    monkeypatch.setattr(torch, "randn_like", torch.ones_like)  # noise = 0.5 on every input
    out = amp.loss(POLICY_S, POLICY_S_NEXT)
    # expert x + 0.5: (1.5, 0.5) -> 0.5 * 3 - 0.25 = 1.25; (2.5, 3.5) -> 0.5 * 10 - 0.25 = 4.75
    # policy x + 0.5: (0.5, 1.5) -> 1.75; (-0.5, 0.5) -> 0.5 * 1 - 0.25 = 0.25
    # E_e[(D - 1)^2] = (0.0625 + 14.0625) / 2; E_p[(D + 1)^2] = (7.5625 + 1.5625) / 2
    assert out["loss_amp"].item() == pytest.approx(7.0625 + 4.5625)
    assert out["d_expert"].item() == pytest.approx(3.0) and out["d_policy"].item() == pytest.approx(1.0)
    assert out["loss_grad"].item() == pytest.approx(6.25)  # ReLU still active: same gradient
    assert clean_d_policy.item() == pytest.approx(0.375)
    # the reward sees clean inputs: D as without noise
    assert torch.allclose(amp.discriminate(POLICY_S, POLICY_S_NEXT), torch.tensor([1.0, -0.25]))


def test_input_noise_is_random_and_must_not_be_negative():
    amp = _tiny()
    amp.cfg.input_noise = 0.3
    assert amp.loss(POLICY_S, POLICY_S_NEXT)["loss_amp"] != amp.loss(POLICY_S, POLICY_S_NEXT)["loss_amp"]
    cfg = AMPConfig(discriminator=MLPConfig(hidden=[1]), input_noise=-0.1)
    with pytest.raises(ValueError, match=r"amp.input_noise must be >= 0 .* got -0.1"):
        AMPComponent(1, cfg, lambda n: (EXPERT_S[:n], EXPERT_S_NEXT[:n]), "cpu")


def test_gradient_penalty_scales_with_coefficient_and_backpropagates():
    amp = _tiny(grad_penalty=0.01)
    out = amp.loss(POLICY_S, POLICY_S_NEXT)
    assert out["loss_grad"].item() == pytest.approx(0.005 * 1.25)
    out["loss_grad"].backward()
    # d/dv of 0.5 w (v^2 (a^2 + b^2)) = w v (a^2 + b^2) = 0.01 * 0.5 * 5 = 0.025
    assert amp.head.weight.grad.item() == pytest.approx(0.025)
    assert amp.trunk[0].weight.grad is not None


def test_style_score_reward_and_mix_by_hand():
    amp = _tiny(reward_coef=2.0)
    # policy D = (1.0, -0.25): score = 1 and 1 - 0.25 * 1.5625 = 0.609375
    score = amp.style_score(POLICY_S, POLICY_S_NEXT)
    assert torch.allclose(score, torch.tensor([1.0, 0.609375]))
    # expert D = (0.5, 4.0): 0.9375, and 1 - 0.25 * 9 < 0 clipped to 0
    assert torch.allclose(amp.style_score(EXPERT_S, EXPERT_S_NEXT), torch.tensor([0.9375, 0.0]))
    style = amp.style_reward(POLICY_S, POLICY_S_NEXT)
    assert torch.allclose(style, torch.tensor([2.0, 1.21875]))
    assert not style.requires_grad
    mixed = amp.mix(torch.tensor([1.0, 2.0]), style)
    assert torch.allclose(mixed, torch.tensor([0.6 * 2.0 + 0.4 * 1.0, 0.6 * 1.21875 + 0.4 * 2.0]))


def test_normalizer_update_changes_inputs():
    amp = AMPComponent(
        2,
        AMPConfig(discriminator=MLPConfig(hidden=[4], activation="relu")),
        lambda n: (torch.zeros(n, 2), torch.zeros(n, 2)),
        "cpu",
    )
    amp.update_normalizer(torch.tensor([[1.0, 10.0], [3.0, 10.0]]))
    assert torch.allclose(amp.normalizer.mean, torch.tensor([2.0, 10.0]))
    # var 1 and 0: the std of the constant feature is floored at normalizer_min_std 0.01
    assert torch.allclose(amp.normalizer.std, torch.tensor([1.0, 0.01]))


def test_observe_policy_merges_as_many_expert_states():
    """The normaliser sees the policy's states and an equal number of expert states."""
    amp = AMPComponent(
        2,
        AMPConfig(discriminator=MLPConfig(hidden=[4], activation="relu")),
        lambda n: (torch.full((n, 2), 4.0), torch.zeros(n, 2)),
        "cpu",
    )
    amp.observe_policy(torch.tensor([[0.0, 2.0], [2.0, 2.0]]))
    # four rows: (0, 2), (2, 2), (4, 4), (4, 4) -> means (2.5, 3), population vars (2.75, 1)
    assert torch.allclose(amp.normalizer.mean, torch.tensor([2.5, 3.0]))
    assert torch.allclose(amp.normalizer.std, torch.tensor([2.75, 1.0]).sqrt())


def test_parameter_groups_cover_discriminator_with_weight_decays():
    cfg = AMPConfig(weight_decay_trunk=1e-3, weight_decay_head=1e-1)
    amp = AMPComponent(5, cfg, lambda n: (torch.zeros(n, 5), torch.zeros(n, 5)), "cpu")
    groups = amp.parameter_groups()
    assert [g["weight_decay"] for g in groups] == [1e-3, 1e-1]
    grouped = [p for g in groups for p in g["params"]]
    assert len(grouped) == len(set(map(id, grouped))) == len(list(amp.parameters()))
    assert groups[1]["params"][0].shape == (1, 512)  # the head: last hidden -> D
    assert groups[0]["params"][0].shape == (1024, 10)  # the trunk reads [s, s'] (2 F)


def test_discriminator_separates_expert_from_policy():
    torch.manual_seed(0)
    shift = torch.tensor([0.1, 0.0, -0.1])

    def expert(n):
        s = torch.randn(n, 3) * 0.3 + 1.0
        return s, s + shift

    cfg = AMPConfig(discriminator=MLPConfig(hidden=[64, 64], activation="relu"), grad_penalty=1.0)
    amp = AMPComponent(3, cfg, expert, "cpu")
    opt = torch.optim.Adam([{**g, "lr": 1e-3} for g in amp.parameter_groups()])
    for _ in range(300):
        s = torch.randn(256, 3) * 0.3 - 1.0  # the "policy": another place, moving the other way
        s_next = s - shift
        amp.update_normalizer(torch.cat((s, expert(256)[0])))
        out = amp.loss(s, s_next)
        opt.zero_grad()
        (out["loss_amp"] + out["loss_grad"]).backward()
        opt.step()
    assert out["d_expert"].item() > 0.5 and out["d_policy"].item() < -0.5
    e_s, e_n = expert(512)
    p_s = torch.randn(512, 3) * 0.3 - 1.0
    assert amp.style_score(e_s, e_n).mean().item() > 0.8
    assert amp.style_score(p_s, p_s - shift).mean().item() < 0.2


def test_feature_gaps_per_block_by_hand():
    """|mean_policy - mean_expert| of the normalised state, averaged within each named block."""
    cfg = AMPConfig(discriminator=MLPConfig(hidden=[4], activation="relu"))
    blocks = {"height": slice(0, 1), "vel": slice(1, 3)}
    s_e = torch.tensor([[1.0, 1.0, 1.0], [1.0, -1.0, 1.0]])
    amp = AMPComponent(3, cfg, lambda n: (s_e[:n], s_e[:n]), "cpu", blocks=blocks)
    with torch.no_grad():
        amp.normalizer.mean.fill_(0.0)
        amp.normalizer.var.fill_(4.0)  # std 2: gaps in units of the running std
        amp.normalizer.count.fill_(100.0)
    s_p = torch.tensor([[0.0, 2.0, 4.0], [4.0, 6.0, 8.0]])  # means [2, 4, 6] -> normalised [1, 2, 3]
    out = amp.loss(s_p, s_p)
    # expert means [1, 0, 1] -> normalised [0.5, 0, 0.5]; |diff| = [0.5, 2, 2.5]
    assert amp.gap_names == ("amp_gap_height", "amp_gap_vel")
    assert out["amp_gap_height"].item() == pytest.approx(0.5)
    assert out["amp_gap_vel"].item() == pytest.approx((2.0 + 2.5) / 2)
    assert (
        "amp_gap_height"
        not in AMPComponent(3, cfg, lambda n: (s_e[:n], s_e[:n]), "cpu").loss(s_p, s_p).keys()
    )


def _random_amp(**kw) -> tuple[AMPComponent, tuple[torch.Tensor, ...]]:
    torch.manual_seed(0)
    cfg = AMPConfig(discriminator=MLPConfig(hidden=[32, 16], activation="relu"), grad_penalty=10.0, **kw)
    data = tuple(torch.randn(64, 3) for _ in range(4))
    amp = AMPComponent(3, cfg, lambda n: (data[2][:n], data[3][:n]), "cpu")
    amp.update_normalizer(torch.cat(data))
    return amp, data


def _loss_and_grads(amp: AMPComponent, data, seed: int = 5) -> dict[str, torch.Tensor]:
    torch.manual_seed(seed)  # the input noise
    out = amp.loss(data[0], data[1])
    amp.zero_grad()
    (out["loss_amp"] + out["loss_grad"]).backward()
    grads = {f"grad_{n}": p.grad.clone() for n, p in amp.named_parameters() if p.grad is not None}
    return {**{k: out[k].detach() for k in ("loss_amp", "loss_grad", "d_expert", "d_policy")}, **grads}


def test_written_out_penalty_equals_autograds_double_backward():
    amp, data = _random_amp(input_noise=0.5)
    explicit = _loss_and_grads(amp, data)
    amp._explicit_grad = False  # the autograd path (what LayerNorm discriminators use)
    for k, v in _loss_and_grads(amp, data).items():
        torch.testing.assert_close(explicit.get(k, torch.zeros_like(v)), v, rtol=1e-5, atol=1e-6)


def test_compiled_loss_matches_eager():
    amp, data = _random_amp(input_noise=0.5)
    eager = _loss_and_grads(amp, data)
    amp.compile_loss(backend="aot_eager")
    for k, v in _loss_and_grads(amp, data).items():
        torch.testing.assert_close(v, eager[k], rtol=1e-5, atol=1e-6)


def test_bf16_loss_within_tolerance():
    amp, data = _random_amp()
    full = _loss_and_grads(amp, data)
    amp.cfg.precision = "bf16"
    low = _loss_and_grads(amp, data)
    for k in ("loss_amp", "loss_grad", "d_expert", "d_policy"):
        # bf16 keeps 8 mantissa bits: one loss agrees to a few percent
        torch.testing.assert_close(low[k], full[k], rtol=5e-2, atol=5e-2)


def test_precision_and_compile_are_validated():
    with pytest.raises(ValueError, match=re.escape("amp.precision must be default | bf16, got 'fp8'")):
        AMPComponent(1, AMPConfig(precision="fp8"), lambda n: (EXPERT_S[:n], EXPERT_S_NEXT[:n]), "cpu")
    cfg = AMPConfig(discriminator=MLPConfig(hidden=[4], activation="relu", layer_norm=True))
    amp = AMPComponent(1, cfg, lambda n: (EXPERT_S[:n], EXPERT_S_NEXT[:n]), "cpu")
    assert amp.loss(POLICY_S, POLICY_S_NEXT)["loss_grad"].item() >= 0.0  # the autograd path
    with pytest.raises(ValueError, match="layer_norm=false"):
        amp.compile_loss(backend="aot_eager")

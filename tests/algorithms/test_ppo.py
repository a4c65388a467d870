"""PPO learner: KL rule, std floor, optimiser layout, checkpoints, and AMP+PPO on a point-mass env."""

from __future__ import annotations

import io

import pytest
import torch
from tensordict import TensorDict
from torchrl.data import Bounded, Composite, Unbounded
from torchrl.envs import Compose, EnvBase, RewardSum, StepCounter, TransformedEnv
from torchrl.envs.utils import ExplorationType, set_exploration_type

from ampbench.algorithms.amp import AMPComponent
from ampbench.algorithms.base import apply_matmul_precision
from ampbench.algorithms.config import AMPConfig, MLPConfig, PPOConfig
from ampbench.algorithms.ppo import PPOLearner, adapt_lr, gaussian_kl

SMALL = MLPConfig(hidden=[32, 32], activation="elu")


pytestmark = pytest.mark.usefixtures("one_thread")  # conftest: tiny nets, one thread


class PointMassEnv(EnvBase):
    """x' = x + 0.1 a (``dim`` dimensions), batched. Observation [x, v], ``amp_obs`` = v = x - x_prev.

    Task reward -|v - 0.05|^2 (a small pull towards the expert's speed); no termination,
    the time limit comes from ``StepCounter(max_steps)``.
    """

    def __init__(
        self, num_envs: int, dim: int = 1, joint_meta: bool = False, device: str = "cpu", extra_obs: int = 0
    ) -> None:
        super().__init__(device=device, batch_size=[num_envs])
        self.dim, self.extra_obs = dim, extra_obs  # extra_obs: constant-one inputs (warm-start tests)
        self.observation_spec = Composite(
            observation=Unbounded((num_envs, 2 * dim + extra_obs)),
            amp_obs=Unbounded((num_envs, dim)),
            shape=(num_envs,),
        )
        self.action_spec = Bounded(-1.0, 1.0, (num_envs, dim))
        self.reward_spec = Unbounded((num_envs, 1))
        self.x = torch.zeros(num_envs, dim, device=device)
        self.v = torch.zeros(num_envs, dim, device=device)
        if joint_meta:  # per-dimension metadata, as the Go2 env exposes (docs: std floors)
            self.action_joint_range = torch.tensor([4.0, 8.0, 2.0])
            self.action_joint_type = torch.tensor([0, 1, 2])

    def _obs(self) -> TensorDict:
        n = self.batch_size[0]
        false = torch.zeros(n, 1, dtype=torch.bool, device=self.device)
        extra = torch.ones(n, self.extra_obs, device=self.device)
        return TensorDict(
            observation=torch.cat((self.x, self.v, extra), -1),
            amp_obs=self.v.clone(),
            done=false,
            terminated=false.clone(),
            batch_size=self.batch_size,
        )

    def _reset(self, td):
        mask = torch.ones(self.batch_size[0], 1, dtype=torch.bool, device=self.device)
        if td is not None and "_reset" in td.keys():
            mask = td["_reset"].reshape(-1, 1)
        self.x = torch.where(mask, torch.rand_like(self.x) * 2 - 1, self.x)
        self.v = torch.where(mask, torch.zeros_like(self.v), self.v)
        return self._obs()

    def _step(self, td):
        self.v = 0.1 * td["action"]
        self.x = self.x + self.v
        out = self._obs()
        out["reward"] = -(self.v - 0.05).square().sum(-1, keepdim=True)
        return out

    def _set_seed(self, seed):
        torch.manual_seed(seed)


def make_env(
    num_envs: int = 8,
    dim: int = 1,
    joint_meta: bool = False,
    max_steps: int = 50,
    device: str = "cpu",
    extra_obs: int = 0,
):
    return TransformedEnv(
        PointMassEnv(num_envs, dim, joint_meta, device, extra_obs),
        Compose(RewardSum(), StepCounter(max_steps)),
    )


def expert_speed(n: int, device: str = "cpu"):
    """Expert pairs (v, v'): a steady walk at 0.03-0.07 per step."""
    v = 0.03 + 0.04 * torch.rand(n, 1, device=device)
    return v, v + 0.005 * torch.randn(n, 1, device=device)


def test_gaussian_kl_by_hand():
    # dim 1: log 2 + (1 + 1) / 8 - 0.5;  dim 2: log 0.5 + 4 / 2 - 0.5  -> sum 1.25
    kl = gaussian_kl(
        torch.tensor([0.0, 1.0]), torch.tensor([1.0, 2.0]), torch.tensor([1.0, 1.0]), torch.tensor([2.0, 1.0])
    )
    assert kl.item() == pytest.approx(1.25, abs=1e-6)


@pytest.mark.parametrize(
    "lr, kl, expected",
    [
        (1e-3, 0.05, 1e-3 / 1.5),
        (1e-3, 0.001, 1.5e-3),
        (1e-3, 0.01, 1e-3),
        (1e-3, 0.0, 1e-3),
        (8e-3, 0.001, 1e-2),
        (1.2e-5, 0.5, 1e-5),
    ],
)
def test_adaptive_lr_rule(lr, kl, expected):
    out = adapt_lr(torch.tensor(lr), torch.tensor(kl), target_kl=0.01)
    assert out.item() == pytest.approx(expected, rel=1e-6)


def test_std_floor_per_joint_type():
    env = make_env(4, dim=3, joint_meta=True)
    learner = PPOLearner(env, PPOConfig(actor=SMALL, critic=SMALL, min_std=[0.05, 0.02, 0.05]), None, 0)
    with torch.no_grad():
        learner.actor_net.head.log_std.fill_(-10.0)
    td = env.reset()
    learner.policy()(td)
    # floors = min_std[type] * range = 0.05*4, 0.02*8, 0.05*2
    assert torch.allclose(td["scale"], torch.tensor([0.2, 0.16, 0.1]).expand(4, 3))


def test_iterate_counters_metrics_and_clamped_actions():
    env = make_env(8)
    cfg = PPOConfig(actor=SMALL, critic=SMALL, num_steps=12, epochs=2, minibatches=3)
    learner = PPOLearner(env, cfg, None, 0)
    for _ in range(5):  # 60 steps: episodes of 50 end inside the run
        learner.iterate()
    assert learner.step == 60 and learner.steps_per_iteration == 12
    assert learner.updates == 5 * 2 * 3  # iterations x epochs x minibatches
    row = learner.metrics.pop()
    for key in (
        "task_reward",
        "reward",
        "loss_objective",
        "loss_critic",
        "loss_entropy",
        "kl",
        "lr",
        "episode_return",
        "episode_length",
    ):
        assert key in row, key
    assert row["episode_length"] == pytest.approx(50.0)
    assert 1e-5 <= row["lr"] <= 1e-2
    ro = learner._rollout
    assert ro.shape == (8, 12)
    assert ro["raw_action"].abs().max() > 1.0  # the Gaussian sample is not clipped...
    assert learner.optim.param_groups[0]["lr"] is learner.lr


def _save_load(state):
    buf = io.BytesIO()
    torch.save(state, buf)
    buf.seek(0)
    return torch.load(buf, weights_only=True)


def test_state_dict_round_trip_all_and_actor():
    env = make_env(4)
    amp_cfg = AMPConfig(
        enabled=True, discriminator=MLPConfig([16], "relu"), batch_size=32, policy_buffer_size=1000
    )
    cfg = PPOConfig(actor=SMALL, critic=SMALL, num_steps=8, epochs=1, minibatches=2, amp=amp_cfg)
    a = PPOLearner(env, cfg, AMPComponent(1, amp_cfg, expert_speed, "cpu"), 0)
    for _ in range(3):
        a.iterate()
    state = _save_load(a.state_dict())
    b = PPOLearner(make_env(4), cfg, AMPComponent(1, amp_cfg, expert_speed, "cpu"), 1)
    b.load_state_dict(state)
    assert b.step == a.step == 24 and b.iteration == 3
    assert b.lr.item() == pytest.approx(a.lr.item()) and b.optim.param_groups[2]["lr"] is b.lr
    obs = TensorDict(observation=torch.randn(4, 2), batch_size=[4])
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        act_a = a.policy()(obs.clone())["action"]
        act_b = b.policy()(obs.clone())["action"]
    assert torch.equal(act_a, act_b)
    for pa, pb in zip(a.critic_net.parameters(), b.critic_net.parameters()):
        assert torch.equal(pa, pb)
    for pa, pb in zip(a.amp.parameters(), b.amp.parameters()):
        assert torch.equal(pa, pb)
    sa, sb = a.optim.state_dict()["state"], b.optim.state_dict()["state"]
    assert all(torch.equal(sa[k]["exp_avg"], sb[k]["exp_avg"]) for k in sa)
    b.iterate()  # and it goes on learning
    c = PPOLearner(make_env(4), cfg, None, 2)
    c.load_state_dict(state, parts="actor")
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        assert torch.equal(c.policy()(obs.clone())["action"], act_a)
    assert c.step == 0
    assert not torch.equal(next(c.critic_net.parameters()), next(a.critic_net.parameters()))


def test_actor_warm_start_into_wider_observation():
    """Terrain runs: the flat actor goes into a wider input layer; new inputs start at zero weight."""
    cfg = PPOConfig(actor=SMALL, critic=SMALL, num_steps=8, epochs=1, minibatches=2)
    flat = PPOLearner(make_env(4), cfg, None, 0)
    flat.iterate()
    wide = PPOLearner(make_env(4, extra_obs=2), cfg, None, 1)
    wide.load_state_dict(_save_load(flat.state_dict()), parts="actor")
    first = wide.actor_net.mlp[0].weight
    assert torch.equal(first[:, :2], flat.actor_net.mlp[0].weight) and torch.all(first[:, 2:] == 0)
    obs = torch.randn(4, 2)
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        a_flat = flat.policy()(TensorDict(observation=obs, batch_size=[4]))["action"]
        wide_obs = torch.cat((obs, torch.full((4, 2), 5.0)), -1)  # whatever the new inputs read
        a_wide = wide.policy()(TensorDict(observation=wide_obs, batch_size=[4]))["action"]
    assert torch.allclose(a_flat, a_wide, atol=1e-6)


def test_amp_shares_adam_with_its_weight_decays():
    amp_cfg = AMPConfig(
        enabled=True, discriminator=MLPConfig([16], "relu"), weight_decay_trunk=1e-3, weight_decay_head=1e-1
    )
    cfg = PPOConfig(actor=SMALL, critic=SMALL, amp=amp_cfg)
    learner = PPOLearner(make_env(4), cfg, AMPComponent(1, amp_cfg, expert_speed, "cpu"), 0)
    groups = learner.optim.param_groups
    assert [g["name"] for g in groups] == ["actor_critic", "disc_trunk", "disc_head"]
    assert [g["weight_decay"] for g in groups] == [0.0, 1e-3, 1e-1]
    assert all(g["lr"] is learner.lr for g in groups)


def test_amp_ppo_imitates_expert_speed():
    """The style reward alone (task weight 0) drives the policy to the expert's speed."""
    torch.manual_seed(0)
    amp_cfg = AMPConfig(
        enabled=True,
        discriminator=MLPConfig([64, 64], "relu"),
        batch_size=256,
        updates_per_iteration=8,
        grad_penalty=1.0,
        reward_coef=2.0,
        style_weight=1.0,
        task_weight=0.0,
        policy_buffer_size=20_000,
    )
    cfg = PPOConfig(
        actor=SMALL,
        critic=SMALL,
        num_steps=24,
        epochs=4,
        minibatches=2,
        init_std=0.3,
        entropy_coef=0.0,
        amp=amp_cfg,
    )
    amp = AMPComponent(1, amp_cfg, expert_speed, "cpu")
    learner = PPOLearner(make_env(16), cfg, amp, 0)
    rows = []
    for _ in range(40):
        learner.iterate()
        rows.append(learner.metrics.pop())
    score = [r["style_score"] for r in rows]
    # a fresh D (about 0) scores everything 0.75; once it has learned to separate, the policy's
    # score drops, then rises as the policy's transitions come to look like the expert's
    trough = min(score[:10])
    last = sum(score[-5:]) / 5
    assert rows[4]["d_expert"] > 0.3 and rows[4]["d_policy"] < -0.3  # it separates early
    for key in ("disc_reward", "loss_amp", "loss_grad", "d_expert", "d_policy", "reward", "task_reward"):
        assert key in rows[-1], key
    assert last >= trough + 0.2, (trough, last)
    # the squared distance to the expert's speed (the task reward here, weighted 0) shrinks
    assert rows[-1]["task_reward"] > 0.3 * rows[0]["task_reward"]
    # the policy's mean action is now near the expert's 0.5 (v = 0.1 a in 0.03..0.07)
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        td = learner.policy()(TensorDict(observation=torch.tensor([[0.0, 0.05]]), batch_size=[1]))
    assert 0.2 < td["action"].item() < 0.8


@pytest.mark.gpu
@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs CUDA")
def test_update_has_no_host_sync_on_cuda():
    """Style reward, GAE, minibatch updates (PPO + discriminator, KL rule) and normaliser updates
    run with CUDA's sync debug mode set to error (the env's own stepping is left out)."""
    amp_cfg = AMPConfig(
        enabled=True,
        discriminator=MLPConfig([64, 64], "relu"),
        batch_size=0,
        updates_per_iteration=20,
        policy_buffer_size=10_000,
    )
    cfg = PPOConfig(actor=SMALL, critic=SMALL, amp=amp_cfg)
    amp = AMPComponent(1, amp_cfg, lambda n: expert_speed(n, "cuda"), "cuda")
    learner = PPOLearner(make_env(64, device="cuda"), cfg, amp, 0)
    learner.iterate()  # first iteration: allocations, lazy storage initialisation
    ro = learner.collect()
    torch.cuda.synchronize()
    torch.cuda.set_sync_debug_mode("error")
    try:
        learner.learn(ro)
    finally:
        torch.cuda.set_sync_debug_mode("default")
    assert set(learner.metrics.pop()) >= {"loss_amp", "kl", "lr", "style_score"}


@pytest.mark.gpu
@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs CUDA")
def test_graphed_minibatch_steps_match_eager_on_cuda():
    """CUDA-graph replays of the minibatch step (with and without the discriminator) = the eager path."""
    runs = []
    for graph in (False, True):
        amp_cfg = AMPConfig(
            enabled=True,
            discriminator=MLPConfig([64, 64], "relu"),
            batch_size=0,
            updates_per_iteration=3,
            policy_buffer_size=10_000,
        )
        torch.manual_seed(0)  # the discriminator's initial weights
        amp = AMPComponent(1, amp_cfg, lambda n: expert_speed(n, "cuda"), "cuda")
        learner = PPOLearner(
            make_env(64, device="cuda"),
            PPOConfig(actor=SMALL, critic=SMALL, amp=amp_cfg, cuda_graph=graph),
            amp,
            0,
        )
        rows = []
        for _ in range(3):  # 3 + 17 minibatch steps per iteration: warm-up, capture, then replays
            learner.iterate()
            rows.append(learner.metrics.pop())
        runs.append((learner, rows))
    (eager, rows_e), (graphed, rows_g) = runs
    assert all(g.captured for g in graphed._graphs.values())
    for re_, rg in zip(rows_e, rows_g):
        for k in (
            "loss_objective",
            "loss_critic",
            "entropy",
            "kl",
            "lr",
            "loss_amp",
            "d_expert",
            "style_score",
        ):
            assert rg[k] == pytest.approx(re_[k], rel=1e-3, abs=1e-5), k
    for pe, pg in zip(eager.optim.param_groups, graphed.optim.param_groups):
        for a, b in zip(pe["params"], pg["params"]):
            torch.testing.assert_close(b, a, rtol=1e-3, atol=1e-5)


def test_value_loss_is_clipped_around_the_old_value_by_hand():
    """Critic loss = value_coef * mean(max((V - R)^2, (V_old + clip(V - V_old, -eps, eps) - R)^2))."""
    cfg = PPOConfig(actor=SMALL, critic=SMALL)
    learner = PPOLearner(make_env(8), cfg, None, 0)
    obs = torch.randn(8, 2)
    with torch.no_grad():
        v = learner.critic(TensorDict(observation=obs, batch_size=[8]))["state_value"]
    v_old = v + torch.tensor([0.5, -0.5, 0.05, -0.05, 1.0, -1.0, 0.0, 0.3]).unsqueeze(-1)
    target = v + torch.linspace(-1, 1, 8).unsqueeze(-1)
    batch = TensorDict(observation=obs, state_value=v_old, value_target=target, batch_size=[8])
    loss = learner.loss_module.loss_critic(batch)[0]  # (loss, clip fraction, explained variance)
    eps = cfg.clip
    clipped = v_old + (v - v_old).clamp(-eps, eps)
    expected = cfg.value_coef * torch.maximum((v - target) ** 2, (clipped - target) ** 2)
    torch.testing.assert_close(loss.reshape(-1), expected.reshape(-1), rtol=1e-5, atol=1e-6)


def _amp_ppo_rows(
    iterations: int, device: str = "cpu", width: int = 32, num_envs: int = 16, **cfg_kw
) -> list[dict]:
    """Metrics rows of a seeded AMP+PPO run on the point mass (3 discriminator steps per iteration)."""
    amp_kw = {k[4:]: cfg_kw.pop(k) for k in list(cfg_kw) if k.startswith("amp_")}
    amp_cfg = AMPConfig(
        enabled=True,
        discriminator=MLPConfig([width, width], "relu"),
        batch_size=0,
        updates_per_iteration=3,
        policy_buffer_size=10_000,
        input_noise=0.5,
        **amp_kw,
    )
    torch.manual_seed(0)  # the discriminator's initial weights
    amp = AMPComponent(1, amp_cfg, lambda n: expert_speed(n, device), device)
    net = MLPConfig([width, width], "elu")
    try:
        learner = PPOLearner(
            make_env(num_envs, device=device), PPOConfig(actor=net, critic=net, amp=amp_cfg, **cfg_kw), amp, 0
        )
        rows = []
        for _ in range(iterations):
            learner.iterate()
            rows.append(learner.metrics.pop())
    finally:
        apply_matmul_precision("highest")  # the flags are process-wide
    return rows


_COMPARED = (
    "loss_objective",
    "loss_critic",
    "entropy",
    "kl",
    "loss_amp",
    "loss_grad",
    "d_expert",
    "d_policy",
)


def test_compiled_iterations_match_eager():
    """algo.compile (PPO and discriminator losses; aot_eager here, inductor in the GPU test) = eager."""
    eager, compiled = _amp_ppo_rows(3), _amp_ppo_rows(3, compile=True, compile_backend="aot_eager")
    for re_, rc in zip(eager, compiled):
        for k in _COMPARED:
            assert rc[k] == pytest.approx(re_[k], rel=1e-5, abs=1e-7), k


@pytest.mark.gpu
@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs CUDA")
def test_inductor_compiled_graphed_iterations_match_eager_on_cuda():  # pragma: no cover - GPU only
    """Inductor-compiled losses inside the captured minibatch graphs = eager float32, to graph tolerance."""
    eager = _amp_ppo_rows(3, device="cuda", num_envs=64, cuda_graph=False)
    compiled = _amp_ppo_rows(3, device="cuda", num_envs=64, compile=True)
    for re_, rc in zip(eager, compiled):
        for k in _COMPARED:
            assert rc[k] == pytest.approx(re_[k], rel=1e-3, abs=1e-5), k


@pytest.mark.gpu
@pytest.mark.skipif(not torch.cuda.is_available(), reason="TF32 needs a CUDA device")
@pytest.mark.parametrize("amp_precision", ["default", "bf16"])
def test_reduced_precision_iteration_within_tolerance_on_cuda(amp_precision):  # pragma: no cover - GPU only
    """One AMP+PPO iteration in TF32 (+ the discriminator in bf16) matches full float32 to a few percent."""
    full = _amp_ppo_rows(1, device="cuda", width=256, num_envs=256)
    low = _amp_ppo_rows(
        1, device="cuda", width=256, num_envs=256, matmul_precision="high", amp_precision=amp_precision
    )
    for k in _COMPARED:
        assert low[0][k] == pytest.approx(full[0][k], rel=5e-2, abs=5e-2), k


def test_matmul_precision_is_validated_and_set_both_ways():
    with pytest.raises(ValueError, match="bf16"):
        PPOLearner(make_env(4), PPOConfig(actor=SMALL, critic=SMALL, matmul_precision="bf16"), None, 0)
    try:
        PPOLearner(make_env(4), PPOConfig(actor=SMALL, critic=SMALL, matmul_precision="high"), None, 0)
        assert torch.backends.cuda.matmul.allow_tf32
        PPOLearner(make_env(4), PPOConfig(actor=SMALL, critic=SMALL), None, 0)
        assert not torch.backends.cuda.matmul.allow_tf32  # a later full-precision learner resets it
    finally:
        apply_matmul_precision("highest")  # the flags are process-wide

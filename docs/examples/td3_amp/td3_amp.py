"""TD3 with optional AMP as a third-party ampbench learner: one module (this file) + one config
(``algo/td3_amp.yaml`` next to it). Importing it registers its config schema and its learner, as
SAC and PPO register theirs: ``AMPBENCH_PLUGINS=docs/examples/td3_amp/td3_amp.py ampbench run ...``
or ``train_td3.py`` beside it. docs/extending.md walks through it; tests/test_docs_examples.py
trains it on Pendulum-v1 and on the Go2 through ampbench's own builders and trainer.

TD3 (Fujimoto et al. 2018): twin Q critics, clipped double-Q targets, target policy smoothing,
delayed actor and target updates. With ``amp.enabled=true`` the stored reward is AMP's mix of the
task reward and the discriminator's style reward, and the discriminator gets its own AdamW
(trunk / head weight decay from ``AMPComponent.parameter_groups()``).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
from typing import Any

import torch
from hydra.core.config_store import ConfigStore
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer

from ampbench.algorithms.base import (
    Learner,
    MetricAccumulator,
    action_bounds,
    check_parts,
    record_env_signals,
)
from ampbench.algorithms.config import AMPConfig, MLPConfig
from ampbench.algorithms.networks import build_mlp, load_widened
from ampbench.core.plugins import register_learner


@dataclass
class TD3Config:
    name: str = "td3_amp"
    actor: MLPConfig = field(default_factory=lambda: MLPConfig(hidden=[256, 256], activation="relu"))
    critic: MLPConfig = field(default_factory=lambda: MLPConfig(hidden=[256, 256], activation="relu"))
    actor_lr: float = 1e-3
    critic_lr: float = 1e-3
    gamma: float = 0.99
    tau: float = 0.005  # target networks: p_target += tau * (p - p_target)
    batch_size: int = 256
    updates_per_step: int = 1  # gradient updates per vectorised env step
    warmup_steps: int = 100  # vectorised steps of uniform random actions before updates
    policy_delay: int = 2  # critic updates per actor / target update
    exploration_noise: float = 0.1  # Gaussian action noise, in units of half the action range
    policy_noise: float = 0.2  # target policy smoothing noise (same units)
    noise_clip: float = 0.5
    capacity: int = 100_000  # replay transitions
    amp: AMPConfig = field(default_factory=AMPConfig)


def register() -> None:
    """``td3_amp_schema`` for ``algo/td3_amp.yaml``, and :func:`build` as the learner of its
    configs. Called when the module is imported."""
    ConfigStore.instance().store(group="algo", name="td3_amp_schema", node=TD3Config)
    register_learner(TD3Config, build)


class _Scaled(nn.Module):
    """The actor's tanh output in [-1, 1] mapped onto the env's action box."""

    def __init__(self, actor: nn.Module, scale: torch.Tensor, bias: torch.Tensor) -> None:
        super().__init__()
        self.actor, self.scale, self.bias = actor, scale, bias

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.actor(obs) * self.scale + self.bias


class TD3Learner(Learner):
    """One env step (``num_envs`` transitions) and ``updates_per_step`` updates per iterate()."""

    def __init__(self, env, cfg: TD3Config, amp=None, seed: int = 0) -> None:
        self.env, self.cfg, self.amp = env, cfg, amp
        self.device = env.device
        self.metrics = MetricAccumulator()
        self.step, self.updates = 0, 0
        self.gen = torch.Generator(device=self.device).manual_seed(seed)
        obs_dim = env.observation_spec["observation"].shape[-1]
        act_dim = env.action_spec.shape[-1]
        low, high = action_bounds(env, self.device)
        self.scale, self.bias = (high - low) / 2, (high + low) / 2
        self.actor = nn.Sequential(build_mlp(obs_dim, act_dim, cfg.actor), nn.Tanh()).to(self.device)
        self.critics = nn.ModuleList(build_mlp(obs_dim + act_dim, 1, cfg.critic) for _ in range(2)).to(
            self.device
        )
        self.actor_target = copy.deepcopy(self.actor).requires_grad_(False)
        self.critics_target = copy.deepcopy(self.critics).requires_grad_(False)
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=cfg.actor_lr)
        self.critic_opt = torch.optim.Adam(self.critics.parameters(), lr=cfg.critic_lr)
        self.disc_opt = torch.optim.AdamW(amp.parameter_groups(), lr=amp.cfg.lr) if amp is not None else None
        self.buffer = TensorDictReplayBuffer(
            storage=LazyTensorStorage(cfg.capacity, device=self.device), batch_size=cfg.batch_size
        )
        self._policy = TensorDictModule(
            _Scaled(self.actor, self.scale, self.bias), in_keys=["observation"], out_keys=["action"]
        )
        self._td = None

    @property
    def steps_per_iteration(self) -> int:
        return 1

    def policy(self) -> TensorDictModule:
        return self._policy

    def _q(self, critics, obs: torch.Tensor, a: torch.Tensor) -> torch.Tensor:
        x = torch.cat((obs, a), dim=-1)
        return torch.stack([c(x).squeeze(-1) for c in critics])  # [2, B]

    def iterate(self) -> None:
        cfg, n = self.cfg, self.num_envs
        td = self._td if self._td is not None else self.env.reset()
        with torch.no_grad():
            if self.step < cfg.warmup_steps:
                a = torch.rand(n, self.scale.numel(), device=self.device, generator=self.gen) * 2 - 1
            else:
                noise = torch.randn(n, self.scale.numel(), device=self.device, generator=self.gen)
                a = (self.actor(td["observation"]) + cfg.exploration_noise * noise).clamp(-1, 1)
        td["action"] = a * self.scale + self.bias
        td, self._td = self.env.step_and_maybe_reset(td)
        nxt = td["next"]
        task = nxt["reward"].reshape(n)
        reward = task
        data = {
            "obs": td["observation"],
            "action": a,
            "next_obs": nxt["observation"],
            "terminated": nxt["terminated"].reshape(n).float(),
        }
        if self.amp is not None:
            s, s_next = td["amp_obs"], nxt["amp_obs"]
            style = self.amp.style_reward(s, s_next)
            reward = self.amp.mix(task, style)
            self.amp.update_normalizer(s_next)
            data.update(amp_obs=s, next_amp_obs=s_next)
            self.metrics.add("disc_reward", style.mean())
        data["reward"] = reward
        self.buffer.extend(TensorDict(data, batch_size=[n]))
        self.metrics.add("task_reward", task.mean())
        self.metrics.add("reward", reward.mean())
        record_env_signals(self.metrics, nxt)  # episode_return, episode_length, the env's reward terms
        self.step += 1
        if self.step > cfg.warmup_steps:
            for _ in range(cfg.updates_per_step):
                self._update()

    def _update(self) -> None:
        cfg = self.cfg
        b = self.buffer.sample()
        with torch.no_grad():
            noise = (
                torch.randn(b["action"].shape, device=self.device, generator=self.gen) * cfg.policy_noise
            ).clamp(-cfg.noise_clip, cfg.noise_clip)
            a_next = (self.actor_target(b["next_obs"]) + noise).clamp(-1, 1)
            q_next = self._q(self.critics_target, b["next_obs"], a_next).min(0).values
            target = b["reward"] + cfg.gamma * (1 - b["terminated"]) * q_next
        loss_q = (self._q(self.critics, b["obs"], b["action"]) - target).square().mean(-1).sum()
        self.critic_opt.zero_grad(set_to_none=True)
        loss_q.backward()
        self.critic_opt.step()
        self.metrics.add("loss_qvalue", loss_q.detach())
        self.updates += 1
        if self.updates % cfg.policy_delay == 0:
            loss_pi = -self._q(self.critics[:1], b["obs"], self.actor(b["obs"])).mean()
            self.actor_opt.zero_grad(set_to_none=True)
            loss_pi.backward()
            self.actor_opt.step()
            self.metrics.add("loss_actor", loss_pi.detach())
            with torch.no_grad():
                for net, tgt in ((self.actor, self.actor_target), (self.critics, self.critics_target)):
                    for p, pt in zip(net.parameters(), tgt.parameters()):
                        pt.lerp_(p, cfg.tau)
        if self.amp is not None:
            for _ in range(self.amp.cfg.updates_per_iteration):
                out = self.amp.loss(b["amp_obs"], b["next_amp_obs"])
                self.disc_opt.zero_grad(set_to_none=True)
                (out["loss_amp"] + out["loss_grad"]).backward()
                self.disc_opt.step()
                for k in ("loss_amp", "loss_grad", "d_expert", "d_policy"):
                    self.metrics.add(k, out[k].detach())

    def state_dict(self) -> dict[str, Any]:
        state = {
            "actor": self.actor.state_dict(),
            "critics": self.critics.state_dict(),
            "actor_target": self.actor_target.state_dict(),
            "critics_target": self.critics_target.state_dict(),
            "actor_opt": self.actor_opt.state_dict(),
            "critic_opt": self.critic_opt.state_dict(),
            "step": self.step,
            "updates": self.updates,
        }
        if self.amp is not None:
            state.update(amp=self.amp.state_dict(), disc_opt=self.disc_opt.state_dict())
        return state

    def load_state_dict(self, state: dict[str, Any], parts: str = "all") -> None:
        check_parts(parts)
        if parts == "actor":  # warm start: wider inputs (terrain observations) start at zero weight
            load_widened(self.actor, state["actor"])
            load_widened(self.actor_target, state["actor"])
            return
        self.actor.load_state_dict(state["actor"])
        self.actor_target.load_state_dict(state["actor_target"])
        self.critics.load_state_dict(state["critics"])
        self.critics_target.load_state_dict(state["critics_target"])
        self.actor_opt.load_state_dict(state["actor_opt"])
        self.critic_opt.load_state_dict(state["critic_opt"])
        self.step, self.updates = int(state["step"]), int(state["updates"])
        if self.amp is not None and "amp" in state:
            self.amp.load_state_dict(state["amp"])
            self.disc_opt.load_state_dict(state["disc_opt"])


def build(env, cfg: TD3Config, amp, seed: int) -> TD3Learner:
    """The registered factory: ``build_learner`` calls it for an ``algo`` config of class TD3Config."""
    return TD3Learner(env, cfg, amp=amp, seed=seed)


register()

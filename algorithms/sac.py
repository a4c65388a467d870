"""SAC on batched TorchRL envs: TorchRL's SACLoss (twin Q, tanh-Gaussian actor, automatic alpha),
n-step returns from a rolling device window, device replay, optional AMP coupling."""

from __future__ import annotations

from typing import Any

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModule
from torchrl.envs import EnvBase
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.objectives import SACLoss, SoftUpdate

from ampbench.algorithms.base import (
    Learner,
    UpdateGraphs,
    action_bounds,
    apply_matmul_precision,
    bf16_autocast,
    check_parts,
    compiled_losses,
    record_env_signals,
)
from ampbench.algorithms.config import ReplayConfig, SACConfig
from ampbench.algorithms.graphed import GraphedUpdate
from ampbench.algorithms.networks import (
    NORM_OBS_KEY,
    action_std_floor,
    load_widened,
    make_obs_norm,
    make_qvalue,
    make_sac_actor,
    policy_with_norm,
)
from ampbench.algorithms.nstep import NStepWindow, nstep_return
from ampbench.algorithms.replay import WEIGHT_KEY, Replay
from ampbench.core.plugins import register_learner

_LOSS_METRICS = ("loss_actor", "loss_qvalue", "loss_alpha", "alpha", "entropy")


class SACLearner(Learner):
    """Soft actor-critic with the paper's extensions; one :meth:`iterate` = one vectorised env step."""

    def __init__(
        self, env: EnvBase, cfg: SACConfig, replay: ReplayConfig, amp: Any = None, seed: int = 0
    ) -> None:
        self._init_state(env, cfg, amp, seed)
        self._credit = 0.0
        self.obs_dim = env.observation_spec["observation"].shape[-1]
        self.act_dim = env.action_spec.shape[-1]
        self.amp_cfg = cfg.amp
        if amp is not None and self.amp_cfg.coupling not in ("actor", "separate"):
            raise ValueError(f"amp.coupling must be actor | separate, got {self.amp_cfg.coupling!r}")
        if amp is not None and self.amp_cfg.reward_timing not in ("collect", "sample"):
            raise ValueError(
                f"amp.reward_timing must be collect | sample, got {self.amp_cfg.reward_timing!r}"
            )
        if cfg.collect_steps < 1 or (cfg.updates_per_collect is not None and cfg.updates_per_collect < 0):
            raise ValueError(
                f"algo.collect_steps must be >= 1 and algo.updates_per_collect >= 0 or null, "
                f"got {cfg.collect_steps} and {cfg.updates_per_collect}"
            )
        self.sample_timing = amp is not None and self.amp_cfg.reward_timing == "sample"
        if self._use_graph and cfg.compile and cfg.compile_mode == "reduce-overhead":
            raise ValueError(
                "algo.compile_mode=reduce-overhead makes CUDA graphs of the losses itself; "
                "use it with algo.cuda_graph=false (cuda_graph graphs the whole update)"
            )
        self._build_networks()
        self._build_optimisers()
        self.replay = Replay(replay, cfg.batch_size, self.device)
        self.window = NStepWindow(
            cfg.n_step,
            cfg.gamma,
            self.num_envs,
            self.device,
            keep_sequence=("task_reward", "amp_obs", "amp_next") if self.sample_timing else (),
        )
        self._sac_losses_fn = compiled_losses(self._sac_losses, cfg, amp)
        apply_matmul_precision(cfg.matmul_precision)  # TF32 / bf16: numerics tested on CUDA
        self._graphs = UpdateGraphs(self._update, self._use_graph, ("update", "update_with_discriminator"))
        # the exploration policy as a graph too: TorchRL's TanhNormal checks its bounds on the host
        # each time it is built (TorchRL 0.13-0.14 skip the check only while a graph is captured)
        self._act_graph = GraphedUpdate(self._explore, self._use_graph)
        self._td = env.reset()

    # --- construction --------------------------------------------------------------------------
    def _build_networks(self) -> None:
        cfg, dev = self.cfg, self.device
        low, high = action_bounds(self.env, dev)
        self.norm = make_obs_norm(self.obs_dim, cfg.obs_norm).to(dev)
        floor = action_std_floor(self.env, cfg.min_std, self.act_dim)
        self.actor = make_sac_actor(self.obs_dim, self.act_dim, cfg.actor, floor, cfg.max_std, low, high).to(
            dev
        )
        qvalue = make_qvalue(self.obs_dim, self.act_dim, cfg.critic).to(dev)
        target_entropy = float(-self.act_dim if cfg.target_entropy is None else cfg.target_entropy)
        # reduction="none": we reduce ourselves, so importance weights apply to the critic loss
        # only and the same code runs on TorchRL 0.13 and 0.14 (no reliance on its auto-weights)
        self.loss = SACLoss(
            self.actor,
            qvalue,
            num_qvalue_nets=2,
            loss_function="l2",
            alpha_init=cfg.init_alpha,
            target_entropy=target_entropy,
            reduction="none",
            scalar_output_mode="exclude",
            use_prioritized_weights=False,
        )
        self.loss.make_value_estimator(gamma=cfg.gamma)
        self.target_updater = SoftUpdate(self.loss, tau=cfg.tau)
        self._policy = policy_with_norm(self.norm, self.actor)

    def _build_optimisers(self) -> None:
        cfg = self.cfg
        # fused AdamW: one kernel per step on CUDA (the paper's 8 updates per step make it count) and
        # on the CPU, where the default per-parameter loop costs ~10 small ops per tensor per step
        kw = {"fused": True}
        if self._use_graph:
            kw["capturable"] = True  # step counters on the device: optimiser steps replay in the graph
        actor_params = [p for p in self.loss.actor_network_params.values(True, True) if p.requires_grad]
        critic_params = [p for p in self.loss.qvalue_network_params.values(True, True) if p.requires_grad]
        # a frozen actor (a control run) keeps its group at rate 0 and no decay: AdamW then leaves
        # it exactly as initialised, while the discriminator groups coupled into this optimiser learn
        actor_lr, actor_wd = (0.0, 0.0) if cfg.freeze_actor else (cfg.actor_lr, cfg.weight_decay)
        groups = [{"params": actor_params, "lr": actor_lr, "weight_decay": actor_wd, "name": "actor"}]
        self.opt_disc = None
        if self.amp is not None:
            disc_groups = [dict(g, lr=self.amp_cfg.lr) for g in self.amp.parameter_groups()]
            if self.amp_cfg.coupling == "actor":
                # one AdamW, separate groups; a group whose grads are None is not stepped at all
                groups += disc_groups
            else:
                self.opt_disc = torch.optim.AdamW(disc_groups, **kw)
        self.opt_actor = torch.optim.AdamW(groups, **kw)
        self.opt_critic = torch.optim.AdamW(
            critic_params, lr=cfg.critic_lr, weight_decay=cfg.weight_decay, **kw
        )
        # no weight decay on log(alpha): it would pull alpha towards 1 regardless of the entropy
        self.opt_alpha = torch.optim.AdamW(
            [self.loss.log_alpha], lr=cfg.alpha_lr, weight_decay=0.0, capturable=self._use_graph
        )
        self._optimisers = {
            "opt_actor": self.opt_actor,
            "opt_critic": self.opt_critic,
            "opt_alpha": self.opt_alpha,
        }
        if self.opt_disc is not None:
            self._optimisers["opt_disc"] = self.opt_disc
        self._clip_groups = (actor_params, critic_params)

    # --- Learner contract ----------------------------------------------------------------------
    @property
    def steps_per_iteration(self) -> int:
        return self.cfg.collect_steps

    def policy(self) -> TensorDictModule:
        return self._policy

    def iterate(self) -> None:
        for _ in range(self.cfg.collect_steps):  # algo.collect_steps: collect N, then update
            self.collect()
            self.step += 1
        self.replay.set_progress(self.step)
        if self.step < self.cfg.warmup_steps or len(self.replay) == 0:
            return
        if self.cfg.updates_per_collect is not None:
            n = self.cfg.updates_per_collect
        else:
            self._credit += self.cfg.updates_per_step * self.cfg.collect_steps
            n = int(self._credit)
            self._credit -= n
        for i, batch in enumerate(self.replay.sample_batches(n)):
            disc = self.amp is not None and i < self.amp_cfg.updates_per_iteration
            self.train_step(batch, disc)

    # --- collection ----------------------------------------------------------------------------
    @torch.no_grad()
    def collect(self) -> None:
        """One vectorised env step into the n-step window (and replay once the window is full)."""
        td = self._td
        if self.step < self.cfg.warmup_steps:
            td["action"] = self.env.action_spec.rand()  # uniform exploration before learning
        else:  # a copy: the graph's output is overwritten by the next replay
            td["action"] = self._act_graph(td.select("observation"))["action"].clone()
        out, self._td = self.env.step_and_maybe_reset(td)
        nxt = out["next"]
        if not self.cfg.freeze_actor:  # a frozen policy keeps its input normalisation too
            self.norm.update(out["observation"])
        task = nxt["reward"].reshape(-1)
        step = TensorDict(
            {
                "observation": out["observation"],
                "action": out["action"],
                "done": nxt["done"].reshape(-1),
                "terminated": nxt["terminated"].reshape(-1),
                "next_observation": nxt["observation"],
                "task_reward": task,
            },
            batch_size=[self.num_envs],
            device=self.device,
        )
        reward = task
        if self.amp is not None:
            reward = self._amp_collect(out, step, task)
        step["reward"] = reward
        transition = self.window.push(step)
        if transition is not None:
            self.replay.extend(transition)
        self._record_env(nxt, task, reward)

    def _explore(self, obs: TensorDictBase) -> dict[str, torch.Tensor]:
        """A sampled action for each world (the policy writes into a shallow copy of ``obs``)."""
        with set_exploration_type(ExplorationType.RANDOM):
            return {"action": self._policy(obs.clone(False))["action"]}

    def _amp_collect(self, out: TensorDictBase, step: TensorDict, task: torch.Tensor) -> torch.Tensor:
        """Store the 1-step AMP pair; style reward with the current discriminator (stored if collect)."""
        s, s_next = out["amp_obs"], out["next", "amp_obs"]
        step["amp_obs"], step["amp_next"] = s, s_next
        self.amp.observe_policy(s)
        style = self.amp.style_reward(s, s_next)
        self.metrics.add("disc_reward", style.mean())
        self.metrics.add("style_score", style.mean() / self.amp_cfg.reward_coef)
        return task if self.sample_timing else self.amp.mix(task, style)

    def _record_env(self, nxt: TensorDictBase, task: torch.Tensor, reward: torch.Tensor) -> None:
        self.metrics.add("task_reward", task.mean())
        if not self.sample_timing:  # with sample timing the optimised reward exists only at sampling
            self.metrics.add("reward", reward.mean())
        record_env_signals(self.metrics, nxt)

    # --- update --------------------------------------------------------------------------------
    def prepare(self, batch: TensorDictBase) -> TensorDictBase:
        """Normalised observations and, for ``reward_timing=sample``, the n-step AMP-mixed reward."""
        td = batch.clone(False)
        td[NORM_OBS_KEY] = self.norm(td["observation"])
        td["next", NORM_OBS_KEY] = self.norm(td["next", "observation"])
        if self.sample_timing:
            b, n = td["task_reward_seq"].shape
            style = self.amp.style_reward(td["amp_obs_seq"].flatten(0, 1), td["amp_next_seq"].flatten(0, 1))
            mixed = self.amp.mix(td["task_reward_seq"], style.view(b, n))
            td["next", "reward"] = nstep_return(mixed, td["alive_seq"], self.cfg.gamma).unsqueeze(-1)
            td["mixed_reward"] = mixed[:, 0]  # logged as "reward" by train_step
        return td

    def _sac_losses(self, td: TensorDictBase) -> dict[str, torch.Tensor]:
        """SAC losses, the critic's weighted by the importance weights (the compiled part)."""
        with bf16_autocast(self.device, self.cfg.matmul_precision == "bf16"):
            q_loss, q_meta = self.loss.qvalue_v2_loss(td)
            a_loss, a_meta = self.loss.actor_loss(td)
        weight = td.get(WEIGHT_KEY, None)
        q_loss = q_loss.float() if weight is None else q_loss.float() * weight
        log_prob = a_meta["log_prob"].float()
        out = {
            "loss_qvalue": q_loss.mean(),
            "loss_actor": a_loss.float().mean(),
            "loss_alpha": self.loss._alpha_loss(log_prob).mean(),
            "alpha": self.loss._alpha,
            "entropy": -log_prob.mean(),
            "td_error": q_meta["td_error"].float(),
        }
        return out

    def _losses(self, td: TensorDictBase, disc: bool, expert=None) -> dict[str, torch.Tensor]:
        """SAC losses and, on discriminator updates, the AMP terms with their total."""
        out = dict(self._sac_losses_fn(td))
        total = out["loss_qvalue"] + out["loss_actor"] + out["loss_alpha"]
        if disc:
            # compiled with algo.compile too: its gradient penalty is written out (no double backward)
            amp_out = self.amp.loss(
                td["amp_obs"][: self.amp_cfg.batch_size],
                td["amp_next"][: self.amp_cfg.batch_size],
                expert=expert,
            )
            out.update({k: amp_out[k] for k in self.amp.metric_names})
            if self.amp_cfg.coupling == "actor":
                # the paper's actor objective J + λ_AMP·L_AMP + λ_grad·L_grad: λ_grad weighs the raw
                # penalty (amp.grad_penalty is the separate discriminator objective's w_gp)
                total = (
                    total
                    + self.amp_cfg.lambda_amp * out["loss_amp"]
                    + self.amp_cfg.lambda_grad * amp_out["grad_penalty"]
                )
            else:
                total = total + out["loss_amp"] + out["loss_grad"]
            if "loss_head" in amp_out.keys():  # amp.head_reg (algorithms/amp_author.py)
                total = total + amp_out["loss_head"]
        out["total"] = total
        return out

    def _update(self, inputs: TensorDictBase, disc: bool) -> dict[str, torch.Tensor]:
        """Losses, backward, clipping, optimiser and target steps: the part replayed as a CUDA graph."""
        td = self.prepare(inputs["batch"])
        expert = (inputs["expert", "obs"], inputs["expert", "next"]) if disc else None
        for opt in self._optimisers.values():
            opt.zero_grad(set_to_none=True)  # None grads: the discriminator group skips its step
        out = self._losses(td, disc, expert)
        out["total"].backward()
        if self.cfg.grad_clip > 0:
            for params in self._clip_groups:
                torch.nn.utils.clip_grad_norm_(params, self.cfg.grad_clip)
        for opt in self._optimisers.values():
            opt.step()
        self.target_updater.step()
        if "mixed_reward" in td.keys():
            out["reward"] = td["mixed_reward"].mean()
        return out

    def train_step(self, batch: TensorDictBase, disc: bool = False) -> dict[str, torch.Tensor]:
        """One gradient update of critic, actor, alpha (and discriminator); returns the losses."""
        inputs = TensorDict(batch=batch, batch_size=[])
        if disc:  # expert pairs drawn here, outside the graph (the expert buffer has its own generator)
            k = min(self.amp_cfg.batch_size, batch.shape[0])
            s_e, s_next_e = self.amp.sample_expert(k)
            inputs["expert"] = TensorDict(obs=s_e, next=s_next_e, batch_size=[k])
        out = self._graphs[disc](inputs)
        if self.replay.prioritized:
            self.replay.update_priority(batch["index"], out["td_error"])
        self.updates += 1
        names = (
            _LOSS_METRICS + (self.amp.metric_names if disc else ()) + (("reward",) if "reward" in out else ())
        )
        self.metrics.add_outputs(out, names)
        return out

    # --- checkpoints ---------------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        state = {
            "step": self.step,
            "updates": self.updates,
            "credit": self._credit,
            "actor": self.actor.state_dict(),
            "norm": self.norm.state_dict(),
            "loss": self.loss.state_dict(),
            "window": self.window.state_dict(),
            "replay": self.replay.state_dict(self.replay.cfg.save_in_checkpoint),
            "rng": torch.get_rng_state(),
        }
        state.update({k: opt.state_dict() for k, opt in self._optimisers.items()})
        if self.amp is not None:
            state["amp"] = self.amp.state_dict()
        if self.device.type == "cuda":
            state["cuda_rng"] = torch.cuda.get_rng_state(self.device)
        return state

    def load_state_dict(self, state: dict[str, Any], parts: str = "all") -> None:
        check_parts(parts)
        if parts == "actor":
            # the actor's parameters are the loss module's actor params: in-place copies reach both
            load_widened(self.actor, state["actor"])
            load_widened(self.norm, state["norm"])
            return
        own = self.loss.state_dict()
        if any(k in own and own[k].shape != v.shape for k, v in state["loss"].items()):
            # the critic's input is [obs, action]: widening it is not a zero-column copy
            raise ValueError(
                "parts='all' needs the checkpoint's observation and action sizes; "
                "use parts='actor' to warm-start into wider inputs"
            )
        self.loss.load_state_dict(state["loss"])
        self.norm.load_state_dict(state["norm"])
        for k, opt in self._optimisers.items():
            opt.load_state_dict(state[k])
        if self.amp is not None:
            self.amp.load_state_dict(state["amp"])
        self.window.load_state_dict(state["window"])
        self.replay.load_state_dict(state["replay"])
        self.step, self.updates, self._credit = (
            int(state["step"]),
            int(state["updates"]),
            float(state["credit"]),
        )
        torch.set_rng_state(state["rng"])
        if "cuda_rng" in state and self.device.type == "cuda":
            torch.cuda.set_rng_state(state["cuda_rng"], self.device)


def build(env: EnvBase, cfg: SACConfig, amp: Any, seed: int, replay: ReplayConfig) -> SACLearner:
    """Registered factory: an ``algo`` config of class SACConfig (+ the ``replay`` group) -> SACLearner."""
    return SACLearner(env, cfg, replay, amp=amp, seed=seed)


# registered on import, as a plugin's learner is (docs/extending.md)
register_learner(SACConfig, build, groups=("replay",))

"""Typed config schemas of the learners (registered in Hydra's ConfigStore by ampbench.composition.schema).

The paper's values are the defaults of ``algo=sac_amp`` and ``algo=ppo_amp`` (yaml files in
``platform/config/algo``). Shapes (observation, action, feature sizes) never appear here: they
are read from the env's specs.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional


@dataclass
class MLPConfig:
    hidden: list[int] = field(default_factory=lambda: [256, 256])
    activation: str = "gelu"  # gelu | relu | leaky_relu | elu | tanh | silu
    layer_norm: bool = False


@dataclass
class AMPConfig:
    """Adversarial Motion Priors: discriminator on (s, s') AMP features, style reward."""

    enabled: bool = False
    discriminator: MLPConfig = field(default_factory=lambda: MLPConfig(hidden=[1024, 512], activation="relu"))
    lr: float = 1e-3  # discriminator learning rate (its own group / optimiser)
    weight_decay_trunk: float = 1e-3
    weight_decay_head: float = 1e-1
    batch_size: int = 8192  # AMP batch (policy and expert each)
    updates_per_iteration: int = 1  # 4 on terrain runs
    grad_penalty: float = 0.01  # w_gp (paper 0.01 for SAC; Escontrela 10 for PPO)
    reward_coef: float = 2.0  # style reward = coef * max(0, 1 - 0.25 (D - 1)^2)
    style_weight: float = 0.6  # total reward = style_weight * style + task_weight * task
    task_weight: float = 0.4
    lambda_amp: float = 0.1  # SAC actor coupling: weight of the LSQ loss
    lambda_grad: float = 0.01  # SAC actor coupling: weight of the gradient penalty
    coupling: str = "actor"  # actor (paper) | separate (own optimiser)
    reward_timing: str = "collect"  # collect | sample
    expert_transitions: int = 200_000  # pre-loaded expert (s, s') pairs (paper 2e7)
    policy_buffer_size: int = 1_000_000  # PPO: policy-transition buffer for the discriminator
    normalizer_min_std: float = 0.01
    # std (in running stds) of Gaussian noise added to the discriminator's normalised inputs in its
    # loss only ("instance noise"): differences smaller than it cannot be told apart, so clips that
    # are narrower than any physical motion do not let D separate the policy by tiny deviations
    input_noise: float = 0.0
    # lessa: E_e[(D - 1)^2] + E_p[(D + 1)^2] + w_gp / 2 E_e||grad D||^2, the penalty on the normalised
    # (noised) inputs D sees (the paper's Eq.). escontrela: Escontrela et al.'s AMP for hardware,
    # 0.5 (E_e[(D - 1)^2] + E_p[(D + 1)^2]) + w_gp E_e||grad D||^2, the penalty's D taken on the
    # expert batch as sampled (raw features: no normaliser, no noise)
    # bce | lsgan (the paper author's xRL code, algorithms/amp_author.py): 0.5 (BCE(D_e, 1) + BCE(D_p, 0))
    # on logits, style reward reward_coef x -log(max(1 - sigmoid(D), 1e-4)); or 0.5 (E(D_e - 1)^2 +
    # E(D_p + 1)^2) with the least-squares style score; both penalise the normalised inputs
    loss: str = "lessa"  # lessa (the paper's Eq.) | escontrela (AMP for hardware) | bce | lsgan
    penalty_on: str = "expert"  # expert | both: gradient penalty 0.5 (E_e + E_p)||grad D||^2
    head_reg: float = 0.0  # + head_reg x sum of squared head weights (the author's 0.05)
    task_reward_transform: str = "none"  # none | zscore_sigmoid: sigmoid(clip(running z-score, -5, 5))
    # bf16: the discriminator's loss under bf16 autocast (CUDA; its GEMMs dominate AMP+PPO's update);
    # default: the learner's float32 matmul mode (matmul_precision). The style reward stays float32.
    precision: str = "default"


@dataclass
class SACConfig:
    name: str = "sac"
    actor: MLPConfig = field(default_factory=lambda: MLPConfig(hidden=[256, 256], activation="gelu"))
    critic: MLPConfig = field(default_factory=lambda: MLPConfig(hidden=[256, 256], activation="gelu"))
    actor_lr: float = 1e-3
    freeze_actor: bool = (
        False  # control run: the policy keeps its initial state; critic, alpha, discriminator learn
    )
    critic_lr: float = 1e-3
    alpha_lr: float = 1e-3
    weight_decay: float = 0.0  # AdamW weight decay (actor, critic, alpha)
    init_alpha: float = 1.0
    target_entropy: Optional[float] = None  # None -> -action_dim
    gamma: float = 0.99
    n_step: int = 1
    tau: float = 0.005  # target smoothing (SoftUpdate eps = 1 - tau)
    batch_size: int = 256
    updates_per_step: float = 1.0  # gradient updates per vectorised env step
    collect_steps: int = 1  # vectorised env steps collected per iteration before its updates
    updates_per_collect: Optional[int] = (
        None  # updates after each collection (null: updates_per_step x collect_steps)
    )
    warmup_steps: int = 100  # vectorised env steps before the first update
    min_std: list[float] = field(default_factory=lambda: [0.0])  # per joint type, units of joint range
    max_std: float = 1.0
    obs_norm: bool = True
    grad_clip: float = 0.0  # 0 = off
    compile: bool = False  # torch.compile the SAC and discriminator losses
    compile_backend: str = "inductor"  # torch.compile backend (aot_eager: fast CPU check)
    compile_mode: Optional[str] = None  # torch.compile mode (reduce-overhead = CUDA graphs)
    matmul_precision: str = "highest"  # highest | high (TF32) | bf16
    cuda_graph: bool = True  # replay the whole update as a CUDA graph (CUDA only)
    amp: AMPConfig = field(default_factory=AMPConfig)


@dataclass
class PPOConfig:
    name: str = "ppo"
    actor: MLPConfig = field(default_factory=lambda: MLPConfig(hidden=[512, 256, 128], activation="elu"))
    critic: MLPConfig = field(default_factory=lambda: MLPConfig(hidden=[512, 256, 128], activation="elu"))
    num_steps: int = 24  # steps per env per iteration
    epochs: int = 5
    minibatches: int = 4
    clip: float = 0.2
    lr: float = 1e-3
    adaptive_lr: bool = True  # KL-adaptive learning rate (rsl_rl rule)
    # (algo.lr=0 cannot make a frozen-policy control: one Adam rate drives actor, critic and discriminator)
    freeze_actor: bool = (
        False  # control run: the actor keeps its initial weights; critic and discriminator learn
    )
    target_kl: float = 0.01
    gamma: float = 0.99
    gae_lambda: float = 0.95
    entropy_coef: float = 0.01
    value_coef: float = 1.0
    max_grad_norm: float = 1.0
    init_std: float = 1.0
    min_std: list[float] = field(default_factory=lambda: [0.0])
    obs_norm: bool = True
    compile: bool = False  # torch.compile the PPO and discriminator losses
    compile_backend: str = "inductor"  # torch.compile backend (aot_eager: fast CPU check)
    compile_mode: Optional[str] = None  # torch.compile mode
    matmul_precision: str = "highest"  # highest | high (TF32 matmuls, CUDA)
    cuda_graph: bool = True  # replay each minibatch update as a CUDA graph (CUDA only)
    amp: AMPConfig = field(default_factory=AMPConfig)


@dataclass
class ReplayConfig:
    """The ``replay`` group: the one node SAC's replay is configured from, but for the batch size.

    The batch size stays the learner's (``algo.batch_size``): the learner draws it for every
    update and takes the AMP coupling's pairs from that batch, and sweeps and presets set it
    there; SACLearner builds its Replay from this node and that size. A learner's default
    capacity is set in ``algo_overrides/<algo>.yaml`` (sac_amp: the paper's table, 1e7; its text
    says 1e6).
    """

    kind: str = "uniform"  # uniform | prioritized | recent
    capacity: int = 1_000_000  # transitions; a learner's default: algo_overrides/<algo>.yaml
    alpha: float = 0.6  # prioritized: priority exponent
    beta: float = 0.4  # prioritized: initial IS exponent, annealed to 1
    beta_steps: int = 100_000  # vectorised steps over which beta goes to 1
    priority_eps: float = 1e-6
    sampler: str = "torch"  # prioritized: torch (GPU-native 64-ary sum tree) | torchrl
    recent_capacity: int = 65_536  # recent: size of the store of newest transitions
    recent_fraction: float = 0.25  # recent: share of each batch drawn from it
    save_in_checkpoint: bool = False  # include replay contents in checkpoints

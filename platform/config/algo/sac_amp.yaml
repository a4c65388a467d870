# AMP+SAC with the paper's settings (Lessa et al., Tables I and II). Its 4096 worlds and replay
# size are the env's and the replay's keys (algo_overrides/sac_amp.yaml); scale=cpu
# (scale_overrides/cpu_sac_amp.yaml) shrinks them for machines without a GPU.
defaults:
  - sac_schema
  - _self_

name: sac_amp
actor: {hidden: [1024, 512], activation: gelu}
critic: {hidden: [1024, 512], activation: gelu}
actor_lr: 1.0e-3
critic_lr: 1.0e-3
alpha_lr: 1.0e-3
weight_decay: 0.0                 # AdamW (actor, critic); alpha never decays
init_alpha: 1.0
gamma: 0.99
n_step: 3
tau: 0.05
batch_size: 16384
updates_per_step: 8
warmup_steps: 100
min_std: [0.01, 0.01, 0.01]       # hip, thigh, calf: units of each joint's range
obs_norm: true
matmul_precision: high            # TF32 matmuls on CUDA (numerics test on the GPU); no effect on the CPU
amp:
  enabled: true
  discriminator: {hidden: [1024, 512], activation: relu}
  batch_size: 8192
  updates_per_iteration: 1        # 4 on terrain runs
  grad_penalty: 0.01
  reward_coef: 2.0
  style_weight: 0.6
  task_weight: 0.4
  lambda_amp: 0.1
  lambda_grad: 0.01
  coupling: actor
  reward_timing: collect
  expert_transitions: 20000000
  # Not in the paper: instance noise (std 2 running stds) on the discriminator's inputs in its loss.
  # The shipped clips are synthetic and narrower than any physical gait, so without it D separates
  # the policy within the first million steps and the style score stays ~0.01 (the style-score
  # runs of 2026-12-16 in docs/results-log.md); algo.amp.input_noise=0 is the paper's discriminator.
  input_noise: 2.0

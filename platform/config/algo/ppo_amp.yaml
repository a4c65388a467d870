# AMP+PPO baseline with the settings of Escontrela et al. 2022 (AMP for hardware); its 4096 worlds
# are env.num_envs (algo_overrides/ppo_amp.yaml).
defaults:
  - ppo_schema
  - _self_

name: ppo_amp
actor: {hidden: [512, 256, 128], activation: elu}
critic: {hidden: [512, 256, 128], activation: elu}
num_steps: 24
epochs: 5
minibatches: 4
clip: 0.2
lr: 1.0e-3
adaptive_lr: true
target_kl: 0.01
gamma: 0.99
gae_lambda: 0.95
entropy_coef: 0.01
value_coef: 1.0
max_grad_norm: 1.0
min_std: [0.05, 0.02, 0.05]       # hip, thigh, calf: units of each joint's range
matmul_precision: high            # TF32 matmuls on CUDA (numerics test on the GPU); no effect on the CPU
amp:
  enabled: true
  discriminator: {hidden: [1024, 512], activation: relu}
  weight_decay_trunk: 1.0e-3
  weight_decay_head: 1.0e-1
  # Escontrela et al. step the discriminator on every PPO minibatch (5 epochs x 4 minibatches),
  # each with as many policy (and expert) pairs as the PPO minibatch: batch_size 0 means that size
  # (24 x 4096 / 4 = 24576 at the paper's scale)
  updates_per_iteration: 20
  batch_size: 0
  grad_penalty: 10.0
  reward_coef: 2.0
  style_weight: 0.6
  task_weight: 0.4
  policy_buffer_size: 1000000
  expert_transitions: 2000000
  # Not in the paper: instance noise (std 2 running stds) on the discriminator's inputs in its loss.
  # The shipped clips are synthetic and narrower than any physical gait, so without it D separates
  # the policy within the first million steps and the style score stays ~0.01 (the style-score
  # runs of 2026-12-16 in docs/results-log.md); algo.amp.input_noise=0 is the paper's discriminator.
  input_noise: 2.0

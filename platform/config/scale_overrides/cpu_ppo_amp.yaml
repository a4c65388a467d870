# @package _global_
# Small AMP+PPO settings for a machine without a GPU (applied by scale=cpu); scale=full keeps
# Escontrela et al.'s values.
total_env_steps: 24000
env:
  num_envs: 16
algo:
  actor:
    hidden: [128, 128]
  critic:
    hidden: [128, 128]
  amp:
    batch_size: 256
    discriminator:
      hidden: [256, 256]
    expert_transitions: 50000
    policy_buffer_size: 50000
log:
  interval: 24
  checkpoint_interval: 96

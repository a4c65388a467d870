# @package _global_
# What algo=ppo_amp sets outside `algo` (config.yaml applies algo_overrides/<algo>.yaml):
# Escontrela et al.'s 4096 worlds; scale=cpu shrinks them (scale_overrides/cpu_ppo_amp.yaml).
env:
  num_envs: 4096

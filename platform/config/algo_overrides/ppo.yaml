# @package _global_
# What algo=ppo sets outside `algo` (config.yaml applies algo_overrides/<algo>.yaml): 8 worlds.
env:
  num_envs: 8

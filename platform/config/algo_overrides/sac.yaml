# @package _global_
# What algo=sac sets outside `algo` (config.yaml applies algo_overrides/<algo>.yaml): 4 worlds
# (one update per collected transition with algo.updates_per_step=4) and a replay of 1e5.
env:
  num_envs: 4
replay:
  capacity: 100000

# @package _global_
# What algo=sac_amp sets outside `algo` (config.yaml applies algo_overrides/<algo>.yaml): the
# paper's 4096 worlds and replay of 1e7 transitions (Table I; its text says 1e6). They are the
# env's and the replay's keys, with the learner's defaults: scale=cpu shrinks both
# (scale_overrides/cpu_sac_amp.yaml), the command line wins over all.
env:
  num_envs: 4096
replay:
  capacity: 10000000

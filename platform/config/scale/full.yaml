# @package _global_
# Full size (sizes only; which settings, paper or ampbench's, is the preset group): the algorithm
# configs' own sizes (4096 envs, batch 16384, ...), and a default length of 100k vectorised steps
# of 4096 worlds (the paper's flat runs used 6e9 transitions: docs/reproducing.md passes
# total_env_steps explicitly). Was called scale=paper before the preset group existed.
scale: full
total_env_steps: 409600000

# @package _global_
# The paper's settings: the algorithm configs' own values (4096 envs, batch 16384, ...), and a
# default length of 100k vectorised steps of 4096 worlds (the paper's flat runs used 6e9
# transitions: docs/reproducing.md passes total_env_steps explicitly).
scale: paper
total_env_steps: 409600000

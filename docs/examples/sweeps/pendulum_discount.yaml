# A new sweep space (docs/extending.md): how plain SAC on Pendulum-v1 depends on the discount,
# the n-step horizon and the replay kind. Copy this file to platform/config/sweep/ and run
#   ampbench sweep sweep=pendulum_discount workers=2
defaults:
  - sweep_schema
  - _self_

direction: maximize
n_trials: 12
sampler: tpe
sampler_seed: 0
pruner: none
n_startup_trials: 4
# Pendulum's reward per step lies in [-16.2736, 0]: fixed bounds put every trial on [0, 1].
objective_metric: task_reward
objective_reduce: last_fraction
objective_fraction: 0.5
objective_bounds: [-16.2736, 0.0]
overrides: [env=gym, env.id=Pendulum-v1, algo=sac]

params:
  algo:
    gamma: {type: float, low: 0.9, high: 0.999}
    n_step: {type: int, low: 1, high: 3}
  replay: {type: categorical, choices: [uniform, prioritized]}

# A minutes-long real sweep on a CPU (plain SAC on gymnasium's Pendulum-v1): for trying the
# machinery and for the tests. ampbench sweep sweep=pendulum_smoke workers=2 total_env_steps=3000
defaults:
  - sweep_schema
  - _self_

direction: maximize
n_trials: 4
sampler: tpe
sampler_seed: 0
pruner: median
n_startup_trials: 2
# Pendulum's reward per step lies in [-(pi^2 + 0.1 * 8^2 + 0.001 * 2^2), 0] = [-16.2736, 0]:
# those fixed bounds map every trial's mean task reward onto [0, 1].
objective_metric: task_reward
objective_reduce: last_fraction
objective_fraction: 0.5
objective_bounds: [-16.2736, 0.0]
heartbeat_interval: 10
max_retry: 1
overrides: [env=gym, env.id=Pendulum-v1, algo=sac]

params:
  algo:
    actor_lr: {type: float, low: 1.0e-4, high: 3.0e-3, log: true}
    critic_lr: {type: float, low: 1.0e-4, high: 3.0e-3, log: true}
    tau: {type: float, low: 0.005, high: 0.05, log: true}
    init_alpha: {type: float, low: 0.05, high: 1.0, log: true}
    batch_size: {type: categorical, choices: [64, 128, 256]}

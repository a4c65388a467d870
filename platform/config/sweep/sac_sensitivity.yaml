# Sensitivity of AMP+SAC to its hyper-parameters (the paper names it as what held SAC back).
# ampbench sweep sweep=sac_sensitivity [workers=N] [storage=URL] [trial overrides...]
defaults:
  - sweep_schema
  - _self_

direction: maximize
n_trials: 64
sampler: tpe                 # tpe | random | grid | cmaes
sampler_seed: 0              # worker i samples with sampler_seed + i
pruner: median               # median | hyperband | none
n_startup_trials: 8
pruner_warmup_steps: 0
# Objective: velocity tracking (reward / its maximum, so already in [0, 1]) averaged over the
# last 20% of the metric rows; the fixed bounds keep every trial of the study on one scale.
objective_metric: tracking_ratio
objective_reduce: last_fraction   # last_fraction | auc | last
objective_fraction: 0.2
objective_bounds: [0.0, 1.0]
seeds_per_trial: 1
heartbeat_interval: 60
max_retry: 1
importance: ped_anova
overrides: [algo=sac_amp]

# Search space, nested like the run config (so `sweep.params.algo.tau.high=0.2` overrides one
# bound): {type: float|int|categorical, low, high, log, step, choices, times}. `times: K`
# draws a ratio and sets the key to value * K. With amp.coupling=actor the discriminator shares
# the actor's Adam, which is blind to a loss's overall scale: the ratio of the two
# discriminator weights and the discriminator's learning rate matter, not lambda_amp alone.
params:
  algo:
    actor_lr: {type: float, low: 1.0e-5, high: 3.0e-3, log: true}
    critic_lr: {type: float, low: 1.0e-5, high: 3.0e-3, log: true}
    batch_size: {type: categorical, choices: [1024, 4096, 16384]}
    updates_per_step: {type: categorical, choices: [1, 2, 4, 8]}
    n_step: {type: int, low: 1, high: 5}
    tau: {type: float, low: 0.005, high: 0.1, log: true}
    init_alpha: {type: float, low: 0.01, high: 1.0, log: true}
    amp:
      lr: {type: float, low: 1.0e-5, high: 3.0e-3, log: true}
      lambda_grad: {type: float, low: 0.01, high: 10.0, log: true, times: algo.amp.lambda_amp}
      style_weight: {type: float, low: 0.2, high: 0.8}
  replay: {type: categorical, choices: [uniform, prioritized, recent]}   # the replay group

# At scale=cpu (the default without CUDA: 32 worlds, batch 512) the GPU batch sizes above would
# make each update cost minutes; trials there draw these instead (specs replace params' own).
cpu_params:
  algo:
    batch_size: {type: categorical, choices: [128, 256, 512]}

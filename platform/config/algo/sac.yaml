# Plain SAC (no AMP), for validating the learner on standard tasks (env=gym env.id=Pendulum-v1).
# Settings that learn Pendulum-v1 in about 5k env steps (tests/algorithms/test_sac_pendulum.py).
defaults:
  - sac_schema
  - _self_

name: sac
actor: {hidden: [64, 64], activation: gelu}
critic: {hidden: [64, 64], activation: gelu}
actor_lr: 1.0e-3
critic_lr: 1.0e-3
alpha_lr: 1.0e-3
gamma: 0.99
n_step: 3
tau: 0.01
batch_size: 256
updates_per_step: 4               # one update per collected transition at 4 envs (algo_overrides/sac.yaml)
warmup_steps: 250
min_std: [0.0]

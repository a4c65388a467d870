# Plain PPO (no AMP), for validating the learner on standard tasks.
defaults:
  - ppo_schema
  - _self_

name: ppo

# Plain SAC (no AMP), for validating the learner on standard tasks (env=gym env.id=Pendulum-v1).
defaults:
  - sac_schema
  - _self_

name: sac

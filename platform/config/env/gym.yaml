# Any gymnasium environment, for validating the learners on standard tasks:
# ampbench run env=gym env.id=Pendulum-v1 algo=sac
defaults:
  - env_schema
  - _self_

name: gym
id: Pendulum-v1

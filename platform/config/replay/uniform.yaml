# Replay: uniform. Capacity defaults to the algo's replay_capacity (sac_amp: the paper's 1e7 transitions).
defaults:
  - replay_schema
  - _self_

kind: uniform
capacity: ${oc.select:algo.replay_capacity,1000000}

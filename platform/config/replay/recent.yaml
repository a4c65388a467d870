# Replay: recent. Capacity defaults to the algo's replay_capacity (sac_amp: the paper's 1e7 transitions).
defaults:
  - replay_schema
  - _self_

kind: recent
capacity: ${oc.select:algo.replay_capacity,1000000}
recent_capacity: 65536     # newest transitions kept apart
recent_fraction: 0.25      # share of each batch drawn from them

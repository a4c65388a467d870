# Replay: recent. Its capacity is set per learner in algo_overrides/<algo>.yaml (sac_amp: the paper's 1e7 transitions).
defaults:
  - replay_schema
  - _self_

kind: recent
recent_capacity: 65536     # newest transitions kept apart
recent_fraction: 0.25      # share of each batch drawn from them

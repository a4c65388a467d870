# Replay: uniform. Its capacity is set per learner in algo_overrides/<algo>.yaml (sac_amp: the paper's 1e7 transitions).
defaults:
  - replay_schema
  - _self_

kind: uniform

defaults:
  - replay_schema
  - _self_

kind: uniform

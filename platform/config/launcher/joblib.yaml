defaults:
  - launcher_schema
  - _self_

name: joblib
n_jobs: 2

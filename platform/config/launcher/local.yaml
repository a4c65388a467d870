defaults:
  - launcher_schema
  - _self_

name: local

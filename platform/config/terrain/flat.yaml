defaults:
  - terrain_schema
  - _self_

name: flat
curriculum: false
in_observation: false

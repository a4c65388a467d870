# The shipped trot clip only (40 frames, 0.819 s, one gait cycle).
defaults:
  - motion_schema
  - _self_

name: trot
clips: [trot]
weights: [1.0]

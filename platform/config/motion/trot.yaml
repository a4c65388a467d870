# The shipped trot clip only (40 frames, 0.819 s, one gait cycle).
defaults:
  - motion_schema
  - _self_

name: trot
clips: [trot]
weights: []   # empty: each clip's own weight (1 for these clips; MotionWeight of a JSON motion file)

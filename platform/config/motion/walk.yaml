# The shipped walk clip only (55 frames, 1.134 s, one gait cycle).
defaults:
  - motion_schema
  - _self_

name: walk
clips: [walk]
weights: []   # empty: each clip's own weight (1 for these clips; MotionWeight of a JSON motion file)

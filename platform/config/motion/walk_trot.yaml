# Multi-gait reference (the paper's default): the shipped walk and trot clips, equal weights.
# Clips are names of shipped clips (envs/motions/clips/<name>.npz, built by `ampbench motions build`)
# or paths to Go2 motion clip files (.npz, see docs/motions.md).
defaults:
  - motion_schema
  - _self_

name: walk_trot
clips: [walk, trot]
weights: []   # empty: each clip's own weight (1 for these clips; MotionWeight of a JSON motion file)

# backend=auto: MuJoCo Warp when CUDA is present, else MuJoCo C
defaults:
  - backend_schema
  - _self_

name: auto
device: auto
threads: 0             # mujoco: thread-pool size (0 = all cores)
nconmax: 0             # mjwarp: contacts per world (0 = model default)
njmax: 0
cuda_graph: true
compile: false         # CPU: compile the task code ahead of time (first env of a size: ~1.5 min, then cached)
iterations: 10
ls_iterations: 20
cone: pyramidal
integrator: Euler

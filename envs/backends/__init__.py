"""ampbench.envs.backends: physics backends (MuJoCo C on the CPU, MuJoCo Warp on CUDA)."""

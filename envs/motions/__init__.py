"""ampbench.envs.motions"""

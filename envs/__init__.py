"""ampbench.envs"""

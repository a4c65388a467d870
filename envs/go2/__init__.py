"""ampbench.envs.go2"""

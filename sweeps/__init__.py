"""ampbench.sweeps"""

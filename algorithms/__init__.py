"""ampbench.algorithms"""

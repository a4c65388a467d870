"""ampbench.analysis"""

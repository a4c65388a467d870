# @package _global_
# Small settings for a machine without a GPU (see scale_overrides/cpu_<algo>.yaml).
scale: cpu

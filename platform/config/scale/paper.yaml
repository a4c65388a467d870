# @package _global_
# The paper's settings: the algorithm configs' own values.
scale: paper

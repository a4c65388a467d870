# @package _global_
# ampbench's defaults: the paper's settings except for the departures listed in
# docs/reproducing.md ("preset=default and preset=paper"), each there with its reason.
preset: default

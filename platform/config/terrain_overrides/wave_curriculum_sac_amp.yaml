# @package _global_
# terrain=wave_curriculum is terrain=wave (terrain/wave_curriculum.yaml extends wave.yaml), so
# its AMP+SAC settings are wave's: extended here, kept in wave_sac_amp.yaml only. (This file is
# looked up by the option's name, which an option's own defaults list cannot change: Hydra allows
# one terrain_overrides choice per config.)
defaults:
  - wave_sac_amp

# @package _global_
# preset=author_code on terrain=author: the author's terrain config (AMP_for_hardware 1e86d305,
# go2_config_amp_sac_terrain.py) where it differs from the flat one that preset=author_code
# gives; each key traced in docs/reproducing.md ("author-code-terrain-settings").
env:
  obs_extra: [last_action, base_lin_vel, base_ang_vel]
  height_scan: true
  command_range: [0.3, 1.0]
  soft_dof_pos_limit: 0.9
  rewards: {dof_pos_limits: -2.0, feet_air_time: 0.0}

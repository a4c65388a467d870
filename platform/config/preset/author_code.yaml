# @package _global_
# The settings of the paper author's public code (nayariml/AMP_for_hardware at 1e86d305, Go2
# AMP-SAC flat config; learner nayariml/xRL-IL at 43a7f42) where they differ from ampbench's
# defaults; each traced to its file and key in docs/reproducing.md ("preset=author_code").
# Flat ground only. Learner settings: preset_overrides/author_code_<algo>.yaml. Sizes (worlds,
# batches, expert transitions) stay the scale group's; command-line overrides win over both.
preset: author_code
env:
  episode_length_s: 20.0
  action_scale: [0.25, 0.25, 0.25]
  obs_extra: [last_action]
  command_obs_scale: 2.0
  lin_vel_obs_scale: 2.0
  ang_vel_obs_scale: 0.25
  noise: {level: 1.0, lin_vel: 0.1, ang_vel: 0.3, gravity: 0.05, joint_pos: 0.03, joint_vel: 1.5, height_scan: 0.1}
  command_from_clips: false
  command_range: [0.65, 1.5]
  command_resample_s: 10.0
  base_height_target: 0.32
  soft_dof_pos_limit: 1.0
  termination_contacts: [base, thigh, calf]
  termination_contact_force: 1.0
  termination_height: -1.0
  termination_tilt: 2.0
  only_positive_rewards: true
  rewards: {feet_air_time: 1.0}
  randomization:
    friction: [1.0, 1.0]
    kp_factor: [0.9, 1.1]
    kd_factor: [0.9, 1.1]
    robot_friction: [0.25, 1.75]
    robot_friction_buckets: 64
    at_creation: [robot_friction, added_base_mass]

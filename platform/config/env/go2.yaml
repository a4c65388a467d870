# The paper's Go2 task (envs/go2_env.py). Observation by default: command, joint positions
# (minus the default pose), joint velocities (x 0.05), projected gravity: the paper's list.
# obs_extra can add last_action, base_lin_vel, base_ang_vel (off: the paper's policy has none).
defaults:
  - env_schema
  - _self_

name: go2
max_episode_steps: 1000        # 30 s at 33 Hz, then truncated (not terminated)
tracking_sigma: 0.25
base_height_target: null       # null -> the reference clips' mean base height
contact_force_limit: 100.0
soft_dof_pos_limit: 0.9
command_margin: 0.1
reset_from_motion: true
obs_extra: []
termination_height: 0.15
termination_tilt: 0.8
rewards:
  tracking_lin_vel_x: 240.0
  lin_vel_z: -15.0
  ang_vel_xy: -1.0
  ang_vel_z: -5.0
  base_height: -2.0
  collision: -1.0
  feet_contact_forces: -2.0
  dof_acc: -2.5e-7
  dof_pos_limits: -4.0
  torques: -5e-5
randomization:
  enabled: true
  added_base_mass: [-1.0, 1.0]
  pd_gain_factor: [0.9, 1.1]
  friction: [0.25, 1.75]

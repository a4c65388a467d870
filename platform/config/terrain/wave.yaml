# The paper's terrain experiment: wave tiles of amplitude 0..3 cm (rows = levels) and wavelengths
# 0.4..2 m (columns), a curriculum that promotes a world once its episode's velocity-tracking reward
# reaches 60 % of the maximum, terrain parameters (amplitude, wavelength) in the observation and the
# DoF-position-limit scale -2. terrain.curriculum=false gives fixed waves (worlds spread over levels).
defaults:
  - terrain_schema
  - _self_

name: wave
curriculum: true
levels: 6
max_amplitude: 0.03
wavelength: [0.4, 2.0]
columns: 4
promote_threshold: 0.6
demote_threshold: 0.3
tile_size: 8.0
resolution: 0.05
spawn_jitter: 1.0
in_observation: true
dof_pos_limits_scale: -2.0

# The paper's terrain experiment: waves whose surface rises from 0 to at most 3 cm (max_height,
# the paper's "maximum undulation height of 3 cm") over 6 levels, wavelengths 0.4..2 m (columns), a
# curriculum that promotes a world once its episode's velocity-tracking reward reaches 60 % of the
# maximum, terrain parameters (amplitude, wavelength) in the observation and the DoF-position-limit
# scale -2. Each (level, column) is a strip 52 m long along the walking direction, so a robot stays
# on its level for a whole 30 s episode at 1.6 m/s (envs/terrain.py). terrain.curriculum=false
# gives fixed waves (worlds spread over levels).
defaults:
  - terrain_schema
  - _self_

name: wave
curriculum: true
levels: 6
max_height: 0.03
wavelength: [0.4, 2.0]
columns: 4
promote_threshold: 0.6
demote_threshold: 0.3
tile_size: 4.0
strip_length: 52.0
resolution: 0.05
spawn_jitter: 1.0
in_observation: true
dof_pos_limits_scale: -2.0

# The paper author's terrain (AMP_for_hardware 1e86d305, go2_config_amp_sac_terrain.py and
# earth_terrain.py): 10 rows x 3 columns of 12 m tiles, two columns of +-3 cm random bumps and
# one of Isaac Gym's wave terrain (+-0.30 m), with the author's curriculum (envs/terrain_author.py).
defaults:
  - terrain_schema
  - _self_

name: author
curriculum: true
levels: 10
columns: 3
tile_size: 12.0
resolution: 0.1
spawn_jitter: 1.0
in_observation: false

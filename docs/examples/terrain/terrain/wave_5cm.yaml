# terrain=wave_5cm: the paper's wave curriculum pushed further - 8 levels, surface up to 5 cm high (the paper
# stops at 3 cm), shorter waves. A new option of the `terrain` group; the heightfield code is
# the built-in wave terrain (envs/terrain.py), so only values change. docs/extending.md.
defaults:
  - wave
  - _self_

levels: 8
max_height: 0.05
wavelength: [0.3, 1.5]

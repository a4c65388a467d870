# The ampbench run config: the paper's study (AMP+SAC on the Go2, flat ground) by default.
# Every group option starts from its typed schema (ampbench/schema.py).
defaults:
  - base_config
  - algo: sac_amp
  - env: go2
  - terrain: flat
  - motion: walk_trot
  - backend: auto
  - replay: uniform
  - launcher: local
  # Per-combination override files (the groups named *_overrides, each `# @package _global_`):
  # chosen by the options above, listed by `ampbench run --cfg job` and in meta.json
  # (override_files). A learner's settings outside `algo`, its worlds (env.num_envs) and replay
  # size (replay.capacity), come from algo_overrides/<algo>.yaml.
  - optional algo_overrides@_global_: ${algo}
  # `scale=cpu` (chosen by the CLI when there is no CUDA and no scale= is given) applies the
  # small settings of scale_overrides/cpu_<algo>.yaml; `scale=full` keeps the algo's values.
  - scale: full
  - optional scale_overrides@_global_: ${scale}_${algo}
  # terrain x algorithm settings of the paper (terrain_overrides/<terrain>_<algo>.yaml; one may
  # extend another, as wave_curriculum_sac_amp.yaml extends wave_sac_amp.yaml)
  - optional terrain_overrides@_global_: ${terrain}_${algo}
  # `preset=default` (ampbench's settings) or `preset=paper` (as the paper states them; the
  # learner-specific part in preset_overrides/<preset>_<algo>.yaml): docs/reproducing.md
  - preset: default
  - optional preset_overrides@_global_: ${preset}_${algo}
  # preset x terrain settings (preset_terrain_overrides/<preset>_<terrain>.yaml), e.g. the author's
  # terrain config for `preset=author_code terrain=author`
  - optional preset_terrain_overrides@_global_: ${preset}_${terrain}
  - _self_

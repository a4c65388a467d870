# The paper's grid (AMP+SAC vs AMP+PPO, 5 seeds, flat then wave warm-started from flat) with
# ampbench's default settings and budgets for one GPU: every run of a stage of one learner fits
# a single <= 9-minute device call with the 5 seeds packed on one card (docs/studies.md, sizing).
defaults:
  - study_schema
  - _self_

name: paper_short
overrides:
  - scale=full          # the paper's sizes (4096 worlds, batch 16384, ...)
  - preset=default      # ampbench's settings (input noise on the discriminator, ...): docs/reproducing.md
  - motion=walk_trot
arms:
  - name: sac_amp
    overrides: [algo=sac_amp]
  - name: ppo_amp
    overrides: [algo=ppo_amp]
stages:
  - name: flat
    overrides: [terrain=flat]
    # 6 minutes of training per run, 5 runs on one card: in docs/results-log.md (2026-12-16)
    # two runs sharing an H100 reached tracking >= 0.8 by 35 s (SAC) / 165 s (PPO) and style >= 0.5
    # by 48 s / 17 s; 5 sharing a card run slower each, so the budget leaves ~2x margin on PPO.
    seconds: 360
    total_env_steps: 200000000  # a cap above what 6 minutes reach (PPO alone: ~390k env steps/s)
    eval: {rollout: true, interval: 0, seconds_per_command: 5.0}
  - name: wave
    overrides: [terrain=wave]
    init_from: flat
    seconds: 360
    total_env_steps: 200000000
    eval: {rollout: true, interval: 0, seconds_per_command: 5.0}
seeds: [0, 1, 2, 3, 4]
reports:
  - {name: flat, stages: [flat]}
  - {name: wave, stages: [wave]}
runs_per_gpu: 5                 # 5 per card fit an H200; an H100 holds 4 flat AMP+SAC runs (16.4 GiB
                                # each with torch's cache and the CUDA context), 3 wave ones (20.6 GiB:
                                # MuJoCo Warp's heightfield contacts): study.runs_per_gpu=4 / 3 there

# The paper's whole comparison (Lessa et al., "Unlocking the Potential of Soft Actor-Critic for
# Imitation Learning"): AMP+SAC against AMP+PPO, multi-gait flat ground, then the wave-terrain
# curriculum warm-started from each seed's flat policy. GPU only: weeks of device time.
defaults:
  - study_schema
  - _self_

name: paper
overrides:
  - scale=full          # 4096 worlds, batch 16384, ... (the algo configs' own values; Tables I and II)
  - preset=paper        # every setting as the paper states it (docs/reproducing.md lists them)
  - motion=walk_trot    # "multi-gait": one policy imitating a walk and a trot, gait by commanded speed
arms:
  - name: sac_amp
    overrides: [algo=sac_amp]
  - name: ppo_amp       # the baseline: Escontrela et al.'s AMP+PPO, as the paper adopts it
    overrides: [algo=ppo_amp]
stages:
  - name: flat
    overrides: [terrain=flat]
    # "about 6e9 steps in 40 h" for the multi-gait runs: transitions (vectorised steps x worlds)
    total_env_steps: 6000000000
    eval: {rollout: true, interval: 0, seconds_per_command: 5.0}
  - name: wave
    overrides: [terrain=wave]   # 6 amplitude levels 0..3 cm, 4 wavelengths 0.4..2 m, promote at 60 %
    init_from: flat             # "warm-started from the flat policies": the same arm's same seed
    # The paper's "roughly 6 million steps in 48 hours" is ambiguous. 6e6 transitions are 1 465
    # vectorised steps of 4096 worlds (minutes, not 48 h); 6e6 vectorised steps are 2.5e10
    # transitions (~160 h at the flat runs' 6e9 / 40 h). The reading chosen: the 48 hours are the
    # budget (budget.seconds, training time) and the transitions are capped at the flat runs'
    # 6e9, as docs/reproducing.md does; whichever comes first ends the run.
    total_env_steps: 6000000000
    seconds: 172800             # 48 h
    eval: {rollout: true, interval: 0, seconds_per_command: 5.0}
seeds: [0, 1, 2, 3, 4]          # "5 seeds per algorithm" (experiment section; a figure says six runs)
reports:
  - {name: flat, stages: [flat]}
  - {name: wave, stages: [wave]}
runs_per_gpu: 1                 # a paper-scale run fills a card's time; several GPUs: study.gpus

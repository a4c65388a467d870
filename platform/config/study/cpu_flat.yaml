# The flat study at laptop scale: AMP+SAC and AMP+PPO on the Go2, flat ground, walk +
# trot clips, 5 seeds each, beside a frozen-policy control of each learner (same seeds, same
# budget), an evaluation rollout of every run and the report; all of it in <= 60 minutes on a
# quiet 2-core CPU. Sizing and the pilot that chose it: docs/studies.md, "study=cpu_flat".
defaults:
  - study_schema
  - _self_

name: cpu_flat
overrides:
  # scale=cpu's sizes (scale_overrides/cpu_<algo>.yaml), kept as they are: 16 worlds, actor and
  # critic 256x256 (SAC) / 128x128 (PPO), discriminator 256x256, AMP batch 256, SAC batch 512
  # and 1 update per vectorised step. These are the sizes whose learning on this CPU has been
  # seen (docs/results.md, CPU; tests/algorithms/test_amp_go2.py); smaller networks or batches
  # would buy steps but no pilot showed they still learn.
  - scale=cpu
  - backend=mujoco         # MuJoCo C: the CPU backend
  # one MuJoCo thread and one torch thread per run (the study gives each of its two packed runs
  # OMP_NUM_THREADS=1, its share of two cores: study_slots.cpu_share): with study.max_parallel=2 the
  # two runs use one core each, which the pilot measured as more total env steps/s than one run on
  # both cores (see max_parallel below)
  - backend.threads=1
  - motion=walk_trot       # the shipped walk and trot clips, equal weights
  # the paper's discriminator, without ampbench's instance noise (std 2 running stds on its loss's
  # inputs): in the pilot (docs/studies.md) the noise kept a fresh discriminator from separating
  # anything in these short runs (style score ~0.7 for every policy) and AMP+PPO's tracking did
  # not rise above its control's; without it, it did (0.70 against 0.65 at 32 000 transitions)
  - algo.amp.input_noise=0
  - log.interval=10        # a metrics row every 10 iterations: >= 100 rows per run for the curves
  - log.checkpoint_interval=500
arms:
  # Budgets in transitions, the same for a learner and its control (a time budget would give them
  # different numbers of transitions: their speeds differ). AMP+SAC is
  # update-bound on the CPU (85 % of an iteration is its one update of batch 512; pilot bench,
  # docs/studies.md): 48 000 transitions = scale=cpu's default run, 3 000 updates, about 2-3
  # minutes per run on a quiet core. AMP+PPO costs less per transition (one update phase per
  # 24 x 16 rollout): 96 000 transitions = 250 iterations.
  - name: sac_amp
    # 16 worlds, as the pilot ran (scale=cpu's AMP+SAC default has 32 since issue 30)
    overrides: [algo=sac_amp, env.num_envs=16, total_env_steps=48000]
  - name: ppo_amp
    overrides: [algo=ppo_amp, total_env_steps=96000]
  # frozen-policy controls (docs/studies.md, "Control runs"): the actor stays as initialised, the
  # critic and the discriminator learn; "learning is visible" = the learner's last-20 % style
  # score and tracking ratio are above its control's, seed by seed.
  # algo.freeze_actor for both learners: the actor and its observation normaliser keep their
  # initial state (SAC: the actor's AdamW group at rate 0; PPO: no gradient reaches the actor;
  # algo.lr=0 would freeze PPO's discriminator too: one Adam drives actor, critic and discriminator).
  # PPO's KL-adaptive rate is off, or a KL of 0 would push the critic's and discriminator's rate
  # to its ceiling of 1e-2 (they learn at 1e-3).
  - name: sac_amp_frozen
    overrides: [algo=sac_amp, env.num_envs=16, total_env_steps=48000, algo.freeze_actor=true]
    control_of: sac_amp
  - name: ppo_amp_frozen
    overrides: [algo=ppo_amp, total_env_steps=96000, algo.freeze_actor=true, algo.adaptive_lr=false]
    control_of: ppo_amp
stages:
  - name: flat
    overrides: [terrain=flat]
    # a cap, not the budget: 20 runs, 2 at a time, are 10 waves; 300 s of training + ~30 s of
    # start-up, final checkpoint and rollout per run keep the whole study under 60 minutes even
    # on a machine too slow to reach the transitions above (the run then ends stopped_by budget)
    seconds: 300
    eval: {rollout: true, interval: 0, seconds_per_command: 3.0}
seeds: [0, 1, 2, 3, 4]
reports:
  - {name: flat, stages: [flat], snapshots: false}
max_parallel: 2

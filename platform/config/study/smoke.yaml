# The study machinery end to end on a CPU in minutes: 2 arms x 2 stages x 2 seeds with tiny
# networks, batches and budgets (the tests' tiny settings). It checks the pipeline (plan, warm
# start, resume, evaluation, report), not learning: 48 transitions teach nothing.
defaults:
  - study_schema
  - _self_

name: smoke
overrides:
  - scale=cpu
  - backend=mujoco
  - env.num_envs=2
  - log.interval=8
  - log.checkpoint_interval=16
  - algo.actor.hidden=[32,32]
  - algo.critic.hidden=[32,32]
  - algo.amp.batch_size=32
  - algo.amp.discriminator.hidden=[32,32]
  - algo.amp.expert_transitions=1000
arms:
  - name: sac_amp
    overrides: [algo=sac_amp, algo.batch_size=32, algo.warmup_steps=4, algo.updates_per_step=1, replay.capacity=1000]
  - name: ppo_amp
    overrides: [algo=ppo_amp, algo.num_steps=8, algo.amp.policy_buffer_size=1000]
stages:
  - name: flat
    overrides: [terrain=flat]
    total_env_steps: 48
    eval: {rollout: true, seconds_per_command: 0.5}
  - name: wave
    overrides: [terrain=wave, terrain.levels=2, terrain.columns=1, terrain.tile_size=3.0, terrain.resolution=0.1]
    init_from: flat
    total_env_steps: 48
    eval: {rollout: true, seconds_per_command: 0.5}
seeds: [0, 1]
reports:
  - {name: flat, stages: [flat], snapshots: false}
  - {name: wave, stages: [wave], snapshots: false}
max_parallel: 2

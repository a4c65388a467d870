# @package _global_
# Small AMP+SAC settings for a machine without a GPU (applied by scale=cpu): the same
# algorithm and task, fewer worlds and smaller networks and batches, so that the default
# `ampbench run` finishes in a few minutes on 2 cores. The full sizes: scale=full.
# 32 worlds and 96 000 transitions: the same 3 000 updates as 16 worlds and 48 000 (the update,
# not the env, is 4/5 of an iteration on a CPU), so the run takes the same time and collects twice
# the data at nearly twice the env steps/s; its learning stayed within the seed spread of the
# 16-world run (issue 30, docs/results.md "CPU: training"). study=cpu_flat keeps 16 worlds.
total_env_steps: 96000
env:
  num_envs: 32
algo:
  batch_size: 512
  updates_per_step: 1
  warmup_steps: 20
  # 256x256 on purpose: the updates are ~4/5 of a CPU iteration, and 128x128 would cut them by a
  # third but learned the task reward more slowly at the same seeds (docs/results.md, 2026-12-17)
  actor:
    hidden: [256, 256]
  critic:
    hidden: [256, 256]
  amp:
    batch_size: 256
    discriminator:
      hidden: [256, 256]
    expert_transitions: 50000
replay:
  capacity: 100000
log:
  interval: 25
  checkpoint_interval: 100

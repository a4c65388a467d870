# @package _global_
# The paper's terrain runs: "we increased the number of discriminator update steps per
# iteration to four" (AMP+SAC; the AMP+PPO baseline keeps Escontrela's per-minibatch updates).
algo:
  amp:
    updates_per_iteration: 4

# @package _global_
# preset=paper, AMP+SAC: the paper's discriminator, without ampbench's instance noise.
algo:
  amp:
    input_noise: 0.0

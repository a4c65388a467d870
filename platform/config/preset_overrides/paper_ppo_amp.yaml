# @package _global_
# preset=paper, AMP+PPO: Escontrela et al.'s setup (the paper: "we adopted the setup and
# hyper-parameters from [Escontrela et al.]"): their discriminator loss, 0.5 (E(D_e - 1)^2 +
# E(D_p + 1)^2) + 10 E||grad D_e||^2 with the penalty on the expert batch as sampled; no instance
# noise; no running observation normalisation (their policy sees the scaled observation as is).
algo:
  obs_norm: false
  amp:
    loss: escontrela
    grad_penalty: 10.0
    input_noise: 0.0

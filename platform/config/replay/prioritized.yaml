# Replay: prioritized. Its capacity is set per learner in algo_overrides/<algo>.yaml (sac_amp: the paper's 1e7 transitions).
defaults:
  - replay_schema
  - _self_

kind: prioritized
alpha: 0.6                 # priority exponent
beta: 0.4                  # initial importance-sampling exponent, annealed to 1
beta_steps: 100000         # vectorised steps over which beta reaches 1
priority_eps: 1.0e-6
sampler: auto              # auto (torch on CUDA, torchrl on CPU) | torch: device sum tree | torchrl: TorchRL's CPU tree

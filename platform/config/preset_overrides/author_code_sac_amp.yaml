# @package _global_
# preset=author_code, AMP+SAC: the author's learner (nayariml/xRL-IL cfg/alg/amp_sac.yaml,
# cfg/alg/actor_critic.yaml, cfg/default.yaml); each key traced in docs/reproducing.md.
algo:
  gamma: 0.97
  actor: {activation: silu}
  critic: {activation: silu}
  min_std: [0.0]
  max_std: 7.389                # exp(2): log-std clamped to [-20, 2]
  grad_clip: 0.5
  weight_decay: 0.01            # AdamW's default, which the author's actor and critic keep
  warmup_steps: 200
  collect_steps: 24
  updates_per_collect: 4
  amp:
    discriminator: {hidden: [512, 256], activation: leaky_relu}
    loss: bce
    penalty_on: both
    head_reg: 0.05
    grad_penalty: 25.0
    lambda_amp: 0.05
    lambda_grad: 0.25           # grad_pen_loss_coef 0.01 x disc_grad_penalty 25
    weight_decay_head: 0.01
    updates_per_iteration: 4
    reward_coef: 1.0
    style_weight: 0.4
    task_weight: 0.6
    task_reward_transform: zscore_sigmoid
    input_noise: 0.0

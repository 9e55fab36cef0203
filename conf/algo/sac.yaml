# @package _global_
# SAC (Haarnoja et al. 2018) with TorchRL's SACLoss: OFF-POLICY (replay buffer).
# Exploration: the squashed-Gaussian policy's own sample, then MBAE on top of it (mbae.enabled).
# MBAE's value: V(s') = min_i Q_i(s', mode π(s')) over the loss's twin Q-networks (PolicyStateValue;
# the soft value's entropy term is left out, docs/learners.md).
# Defaults: TorchRL's sota-implementations/sac/config.yaml (and sac/utils.py for the actor's
# biased-softplus scale, at least 0.1). Its algo keys are SACConfig's (torchrl_mbae/pipeline/config/learners.py).
defaults:
  - /algo_schema@algo: sac
  - _self_
optim:
  utd_ratio: 1.0
  actor_lr: 3.0e-4
  value_lr: 3.0e-4
network:
  actor_hidden: [256, 256]
  value_hidden: [256, 256]
  activation: relu
collector:
  # sota collects with one env; the schema's 10 batched envs give the same frames in fewer steps
  frames_per_batch: 1_000
  init_random_frames: 25_000
replay_buffer:
  size: 1_000_000
  batch_size: 256
mbae:
  # the TanhNormal's scale is that of the pre-tanh Gaussian, not of the action: the half-range, with
  # TD3's step sizes (conf/algo/td3.yaml: 0.1 -> 0.01, the reference's measured in a 0.1 noise std)
  step_scale: range
  action_lr_init: 0.1
  action_lr_end: 0.01
dyna:
  # DYNA trains a state-value network; SAC has none
  every: 0

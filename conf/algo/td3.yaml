# @package _global_
# TD3 (Fujimoto et al. 2018) with TorchRL's TD3Loss: OFF-POLICY (replay buffer).
# Exploration: constant Gaussian noise on the deterministic actor's action (AdditiveGaussianModule),
# then MBAE on top of it (mbae.enabled). MBAE's value: V(s') = min_i Q_i(s', π(s')) over the loss's twin
# Q-networks (torchrl_mbae.modules.PolicyStateValue).
# Defaults: TorchRL's sota-implementations/td3/config.yaml (and td3/utils.py for the noise std); its
# algo keys are TD3Config's (torchrl_mbae/pipeline/config/learners.py).
defaults:
  - /algo_schema@algo: td3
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
  # a deterministic actor has no std to measure the step in: the half-range, with the reference's
  # step sizes (1 -> 0.1 of the policy's std) times the noise std 0.1, so that MBAE's step is measured
  # in the exploration noise's std as the reference's is in the policy's; at 1 -> 0.1 of the half-range
  # the step was ~2.5 on the 10-D particle world's [-1, 1] box, a jump to its corners, not a nudge
  step_scale: range
  action_lr_init: 0.1
  action_lr_end: 0.01
dyna:
  # DYNA trains a state-value network; TD3 has none
  every: 0

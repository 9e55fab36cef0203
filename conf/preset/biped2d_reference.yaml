# @package _global_
# The reference code's CACLA + MBAE settings on the 2D biped:
#   python train.py preset=biped2d_reference   (mbae.enabled=false: its CACLA arm, which differs in MBAE alone)
# Facts from FracturedPlane/SMBAE settings/biped2dImitation/CACLA/SMBAE_GAN.json (docs/reference/biped2d_settings.md); each comment names
# the original key. reference_mbae_scheme.yaml holds the values every MBAE
# file shares. The original ran the authors' own simulator (80-D state, 7-D action, 512-step episodes),
# so the episode length and action bounds stay this env's.
defaults:
  - reference_mbae_scheme
  - override /env: biped2d
  - _self_
preset:
  name: biped2d_reference
  env: biped2d
  algos: [cacla]
algo:
  gamma: 0.95                  # discount_factor
  std: 0.15                    # exploration_rate, the Gaussian std per action half-range
  target_update_interval: 500  # steps_until_target_network_update
  # dont_use_advantage: true: A_CACLA.trainActor gives every δ > 0 row the weight 1, not δ (the scheme's td)
  weighting: none
exploration:
  temperature_exponent: 2.5    # initial_temperature
  temperature_min: 0.25        # min_epsilon
  annealing_num_steps: 2_560_000  # rounds · epochs · max_epoch_length = 1000 · 5 · 512
mbae:
  p: 0.3                       # model_based_action_omega
  # anneal_mbae: false and no use_std_avg_as_mbae_learning_rate: a constant step of
  # action_learning_rate (1.5) action half-ranges, times |N(0,1)|, along g / std(g)
  schedule: linear
  action_lr_init: 1.5
  action_lr_end: 1.5
  step_scale: range
  use_reward_model: true       # train_reward_predictor
dyna:
  every: 1                     # dyna_update_lag_steps
replay_buffer:
  reward_bounds: [0.0, 1.0]    # reward_bounds
optim:
  value_lr: 1.0e-3             # critic_learning_rate
network:
  actor_hidden: [128, 64, 32]        # policy_network_layer_sizes
  value_hidden: [128, 64, 32, 16]    # critic_network_layer_sizes
  activation: leaky_relu             # activation_type: leaky_rectify
  actor_mean_output: linear          # last_policy_layer_activation_type
collector:
  total_frames: 2_560_000      # at most rounds · epochs · max_epoch_length

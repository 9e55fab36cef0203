# @package _global_
# The reference code's CACLA + MBAE settings on the 10-D particle world:
# `python train.py preset=particle10d_reference` (the paper's own CACLA file, which differs in more
# than MBAE, is particle10d_reference_cacla.yaml). Each value names the key of FracturedPlane/SMBAE's
# settings/particleSim/CACLA/10D/SMBAE_GAN_10D.json it comes from (all of them:
# docs/reference/particle10d_settings.md); reference_mbae_scheme.yaml holds the values every
# MBAE file shares. Keys not set here keep the defaults (env: particle, 10-D, hidden position;
# world_model: gan; one update per 8 frames, the reference's sim_action_per_training_update: 8).
defaults:
  - reference_mbae_scheme
  - _self_
preset:
  name: particle10d_reference
  env: particle
  algos: [cacla]
algo:
  gamma: 0.8                   # discount_factor
  std: 0.1                     # exploration_rate (of the action half-range; action_bounds ±1)
  target_update_interval: 500  # steps_until_target_network_update
exploration:
  temperature_exponent: 3.0    # initial_temperature, the exponent of annealing_schedule: log
  temperature_min: 0.35        # min_epsilon
  # K: rounds · epochs · max_epoch_length = 500 · 10 · 100 steps (τ is annealed over rounds)
  annealing_num_steps: 500_000
mbae:
  p: 0.25                      # model_based_action_omega (of the exploring actions)
  # anneal_mbae: true and use_std_avg_as_mbae_learning_rate: true: the step is τ · σ · |N(0,1)| · g/std(g)
  schedule: temperature
  action_lr_init: 1.0
  step_scale: policy_std       # use_std_avg_as_mbae_learning_rate
  value_use_target: true       # mbae_value_use_target_net
  use_reward_model: true       # train_reward_predictor
dyna:
  every: 5                     # dyna_update_lag_steps
replay_buffer:
  reward_bounds: [-5.0, 5.0]   # reward_bounds
env:
  state_bounds: [-8.0, 8.0]    # state_normalization: given, state_bounds
optim:
  value_lr: 1.0e-3             # critic_learning_rate
network:
  actor_hidden: [128, 64, 32]        # policy_network_layer_sizes
  value_hidden: [128, 64, 32, 16]    # critic_network_layer_sizes
  activation: leaky_relu             # activation_type: leaky_rectify
  actor_mean_output: linear          # last_policy_layer_activation_type: linear

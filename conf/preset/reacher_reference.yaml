# @package _global_
# The reference code's CACLA + MBAE settings on Reacher:
#   python train.py preset=reacher_reference   (mbae.enabled=false: its CACLA arm, which differs in MBAE alone)
# Facts from FracturedPlane/SMBAE settings/openAIGym/Reacher2D/CACLA/SMBAE_GAN.json (docs/reference/reacher_settings.md); each comment names
# the original key. reference_mbae_scheme.yaml holds the values every MBAE
# file shares. The original ran Roboschool's Reacher-v1 (256-step episodes); this env keeps
# Gymnasium's 50.
defaults:
  - reference_mbae_scheme
  - override /env: reacher
  - _self_
preset:
  name: reacher_reference
  env: reacher
  algos: [cacla]
algo:
  gamma: 0.95                  # discount_factor
  std: 0.15                    # exploration_rate, the Gaussian std per action half-range
  target_update_interval: 100  # steps_until_target_network_update
exploration:
  temperature_exponent: 3.0    # initial_temperature
  temperature_min: 0.25        # min_epsilon
  annealing_num_steps: 1_280_000  # rounds · epochs · max_epoch_length = 500 · 10 · 256
mbae:
  p: 0.25                      # model_based_action_omega
  # anneal_mbae and use_std_avg_as_mbae_learning_rate: the step is τ · σ · |N(0,1)| · g/std(g)
  schedule: temperature
  action_lr_init: 1.0
  step_scale: policy_std
  use_reward_model: true       # train_reward_predictor
dyna:
  every: 10                    # dyna_update_lag_steps
replay_buffer:
  reward_bounds: [-5.5, 5.5]   # reward_bounds
optim:
  value_lr: 1.0e-4             # critic_learning_rate
network:
  actor_hidden: [64, 32]       # policy_network_layer_sizes
  value_hidden: [64, 32, 16]   # critic_network_layer_sizes
  activation: leaky_relu       # activation_type: leaky_rectify
  actor_mean_output: linear    # last_policy_layer_activation_type
collector:
  total_frames: 1_280_000      # at most rounds · epochs · max_epoch_length

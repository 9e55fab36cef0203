# @package _global_
# The reference code's CACLA + MBAE settings on HalfCheetah:
#   python train.py preset=halfcheetah_reference   (mbae.enabled=false: its CACLA arm, which differs in MBAE alone)
# Facts from FracturedPlane/SMBAE settings/openAIGym/HalfCheeta2D/CACLA/SMBAE_GAN.json (docs/reference/halfcheetah_settings.md); each comment names
# the original key. reference_mbae_scheme.yaml holds the values every MBAE
# file shares. The original ran Roboschool's HalfCheetah-v1 (512-step episodes); this env keeps
# Gymnasium's limits. num_mbae_steps is 8 there, iterated gradient steps from the same action;
# one step here (iterating it is the action optimisation of docs/learners.md).
defaults:
  - reference_mbae_scheme
  - override /env: halfcheetah
  - _self_
preset:
  name: halfcheetah_reference
  env: halfcheetah
  algos: [cacla]
algo:
  gamma: 0.95                  # discount_factor
  std: 0.5                     # exploration_rate, the Gaussian std per action half-range
  target_update_interval: 200  # steps_until_target_network_update
exploration:
  temperature_exponent: 3.25   # initial_temperature
  temperature_min: 0.25        # min_epsilon
  annealing_num_steps: 2_560_000  # rounds · epochs · max_epoch_length = 1000 · 5 · 512
mbae:
  p: 0.25                      # model_based_action_omega
  # no anneal_mbae, use_std_avg_as_mbae_learning_rate: true: the step is σ · |N(0,1)| · g/std(g)
  schedule: linear
  action_lr_init: 1.0
  action_lr_end: 1.0
  step_scale: policy_std
  use_reward_model: true       # train_reward_predictor
dyna:
  every: 5                     # dyna_update_lag_steps
replay_buffer:
  reward_bounds: [-10.5, 10.5] # reward_bounds
  running_reward_bounds: true # keep_running_mean_std_for_scaling (reward_bounds: where they start)
optim:
  value_lr: 2.0e-4             # critic_learning_rate
network:
  actor_hidden: [64, 64, 32]   # policy_network_layer_sizes
  value_hidden: [128, 32, 16]  # critic_network_layer_sizes
  activation: tanh             # activation_type
  actor_mean_output: tanh      # last_policy_layer_activation_type
collector:
  total_frames: 2_560_000      # at most rounds · epochs · max_epoch_length

# @package _global_
# The reference code's CACLA + MBAE settings on the Membrane move-to-target task:
#   python train.py preset=membrane_target_reference   (mbae.enabled=false: its CACLA arm, which differs in MBAE alone)
# Facts from FracturedPlane/SMBAE settings/openAIGym/Membrane/MoveToTarget/CACLA/SMBAE_GAN.json (docs/reference/membrane_target_settings.md); each comment names
# the original key. reference_mbae_scheme.yaml holds the values every MBAE
# file shares. The original ran robotic-drl's Box2D task, which envs/membrane/ models.
defaults:
  - reference_mbae_scheme
  - override /env: membrane_target
  - _self_
preset:
  name: membrane_target_reference
  env: membrane_target
  algos: [cacla]
algo:
  gamma: 0.95                  # discount_factor
  std: 0.25                    # exploration_rate, the Gaussian std per action half-range
  target_update_interval: 200  # steps_until_target_network_update
exploration:
  temperature_exponent: 5.0    # initial_temperature
  temperature_min: 0.25        # min_epsilon
  annealing_num_steps: 640_000 # rounds · epochs · max_epoch_length = 500 · 5 · 256
mbae:
  p: 0.25                      # model_based_action_omega
  # anneal_mbae and use_std_avg_as_mbae_learning_rate: the step is τ · σ · |N(0,1)| · g/std(g)
  schedule: temperature
  action_lr_init: 1.0
  step_scale: policy_std
  value_use_target: true       # mbae_value_use_target_net
  use_reward_model: true       # train_reward_predictor
dyna:
  every: 5                     # dyna_update_lag_steps
replay_buffer:
  reward_bounds: [-35.5, 5.5]  # reward_bounds
  running_reward_bounds: true # keep_running_mean_std_for_scaling (reward_bounds: where they start)
optim:
  value_lr: 1.0e-4             # critic_learning_rate
network:
  actor_hidden: [256, 128, 32] # policy_network_layer_sizes
  value_hidden: [256, 128, 32] # critic_network_layer_sizes
  activation: leaky_relu       # activation_type: leaky_rectify
  actor_mean_output: linear    # last_policy_layer_activation_type
collector:
  total_frames: 640_000        # at most rounds · epochs · max_epoch_length

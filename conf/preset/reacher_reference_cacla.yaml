# @package _global_
# The reference code's CACLA settings on Reacher, its CACLA baseline's file as a preset:
# `python train.py preset=reacher_reference_cacla mbae.enabled=false`. Each value names
# the key of FracturedPlane/SMBAE's settings/openAIGym/Reacher2D/CACLA/CACLA_RoboSchoolReacher-v1.json it
# comes from, or says what that code did where the file leaves the key out
# (docs/reference/reacher_settings.md lists both files; reacher_reference.yaml is the MBAE file,
# SMBAE_GAN.json). Caution: this file is not CACLA alone. It trains the forward model
# (train_forward_dynamics: true) with use_model_based_action_optimization: true, so ModelEvaluation.py
# took MBAE actions in its run, on half of the exploring ones (model_based_action_omega: 0.5), with the
# constant step below; only DYNA was off (train_critic_on_fd_output: false). The world model and DYNA
# are the arm's here. The original ran Roboschool's Reacher-v1 (action bounds ±1.2, 256-step episodes);
# the episode length (Gymnasium's 50) and action bounds stay this env's.
defaults:
  - override /env: reacher
  - _self_
preset:
  name: reacher_reference_cacla
  env: reacher
  algos: [cacla]
algo:
  gamma: 0.975                 # discount_factor
  std: 0.15                    # exploration_rate (of the action half-range)
  target_update: hard
  target_update_interval: 500  # steps_until_target_network_update
  # A_CACLA.trainActor weights the δ > 0 rows by δ / (1 − γ) (dont_use_advantage: false); its
  # normalize_advantage: true is never read, so it stays off
  weighting: td
  # only_use_exp_actions_for_poli_updates: true; A_CACLA.trainActor keeps only the exploring rows
  # (exp_actions != 0) whatever the key says: its test of the key is commented out
  actor_exploratory_only: true
exploration:
  gate: temperature            # with probability τ the Gaussian sample, else the policy mean
  # annealing_schedule: log: τ = (1 − ln(1 + round / rounds))^initial_temperature, clamped to
  # [min_epsilon, epsilon]
  schedule: log
  temperature_exponent: 2.25   # initial_temperature
  temperature_min: 0.25        # min_epsilon
  annealing_num_steps: 1_280_000  # rounds · epochs · max_epoch_length = 500 · 10 · 256
mbae:
  p: 0.5                       # model_based_action_omega (of the exploring actions)
  gated: true                  # the reference code's MBAE is a branch of its exploring actions
  start_from: mean             # use_random_actions_for_MBAE: false (the step starts at the mean)
  # anneal_mbae and use_std_avg_as_mbae_learning_rate are not set: a constant step of
  # action_learning_rate in units of the action half-range
  schedule: linear
  action_lr_init: 0.5          # action_learning_rate
  action_lr_end: 0.5
  step_scale: range
  # the reference code's MBAE τ is the exploration's (read with mbae.schedule=temperature only)
  annealing_num_steps: ${exploration.annealing_num_steps}
  normalize: std               # action_grads / np.std(action_grads), the same code for every file
  random_length: true          # randomize_MBAE_action_length
  num_samples: 1               # num_mbae_steps
  value_use_target: false      # mbae_value_use_target_net is not set
  use_reward_model: true       # train_reward_predictor
world_model:
  type: gan                    # train_gan (train_gan_with_gaussian_noise: a noise input)
  lr: 1.0e-3                   # fd_learning_rate
  reward_lr: 1.0e-3            # fd_learning_rate (the reward network's Adam uses it too)
dyna:
  # dyna_update_lag_steps; the file's train_critic_on_fd_output: false (the MBAE file's too) took no
  # DYNA step, which is the arm's here
  every: 10
  lr: 1.0e-4                   # learning_rate (the reference's DYNA Adam ran at the actor's rate)
replay_buffer:
  size: 10_000                 # expereince_length
  batch_size: 32               # batch_size (value_function_batch_size is not set: the same)
  reward_bounds: [-5.5, 5.5]   # reward_bounds
  running_reward_bounds: true # keep_running_mean_std_for_scaling (reward_bounds: where they start)
  reward_discount_scale: true  # the replay memory's reward · (1 − discount_factor)
optim:
  utd_ratio: 0.125             # sim_action_per_training_update: 8 (training_updates_per_sim_action: 1)
  actor_lr: 1.0e-4             # learning_rate
  value_lr: 1.0e-4             # critic_learning_rate
network:
  actor_hidden: [64, 32]       # policy_network_layer_sizes (model_type DeepNNAdaptive, no dropout)
  value_hidden: [64, 32, 16]   # critic_network_layer_sizes
  activation: leaky_relu       # activation_type: leaky_rectify
  actor_mean_output: linear    # last_policy_layer_activation_type
collector:
  total_frames: 1_280_000      # at most rounds · epochs · max_epoch_length = 500 · 10 · 256
# No counterpart here: the L2 penalties critic_regularization_weight: 1e-6 and regularization_weight:
# 1e-5 (regularization_type "kl" is not the code's "KL_Divergence", so it is plain L2);
# state_normalization: variance with keep_running_mean_std_for_scaling: true for the states (the replay
# memory's state bounds follow a running mean ± 2 std of every stored transition, util/ExperienceMemory.py;
# the rewards' running bounds are replay_buffer.running_reward_bounds; the MBAE file keeps both fixed);
# keep_seperate_fd_exp_buffer: true (the forward model draws its batches from its own copy of the replay
# memory instead of training on the critic's batch). Keys that do nothing in this off-policy A_CACLA run:
# num_on_policy_rollouts, use_multiple_policy_updates, anneal_on_policy, clear_exp_mem_on_poli, GAE_lambda, use_GAE,
# kl_divergence_threshold, std_entropy_weight, policy_loss_weight, give_mbae_actions_to_critic (not set:
# the code changes only where it is false, so the critic trains on the MBAE rows, as here), omega (0.0: no
# hand-made actions), debug_actor, debug_critic, queue_size_limit.

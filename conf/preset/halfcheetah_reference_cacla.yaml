# @package _global_
# The reference code's CACLA settings on HalfCheetah, its CACLA baseline's file as a preset:
# `python train.py preset=halfcheetah_reference_cacla mbae.enabled=false`. Each value
# names the key of FracturedPlane/SMBAE's settings/openAIGym/HalfCheeta2D/CACLA/RoboschoolHalfCheetah-v1.json
# (data folder "Normal") it comes from, or says what that code did where the file leaves the key out
# (docs/reference/halfcheetah_settings.md lists both files; halfcheetah_reference.yaml is the MBAE file,
# SMBAE_GAN.json). Caution: this file is not CACLA alone. It trains the forward model
# (train_forward_dynamics: true) with use_model_based_action_optimization: true, so ModelEvaluation.py
# took MBAE actions in its run too, on 25 % of the exploring ones; it differs from the MBAE file only in
# num_mbae_steps (1 against 8) and perform_mbae_episode_sampling (not set against true), and
# halfcheetah_reference.yaml already maps num_mbae_steps to one step and has no episode sampling, so the
# two presets compose the same config. The world model and DYNA are the arm's. The original ran
# Roboschool's HalfCheetah-v1 (26-D observation, action bounds ±1.2, 512-step episodes); the episode
# length and action bounds stay this env's.
defaults:
  - override /env: halfcheetah
  - _self_
preset:
  name: halfcheetah_reference_cacla
  env: halfcheetah
  algos: [cacla]
algo:
  gamma: 0.95                  # discount_factor
  std: 0.5                     # exploration_rate (of the action half-range)
  target_update: hard
  target_update_interval: 200  # steps_until_target_network_update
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
  temperature_exponent: 3.25   # initial_temperature
  temperature_min: 0.25        # min_epsilon
  annealing_num_steps: 2_560_000  # rounds · epochs · max_epoch_length = 1000 · 5 · 512
mbae:
  p: 0.25                      # model_based_action_omega (of the exploring actions)
  gated: true                  # the reference code's MBAE is a branch of its exploring actions
  start_from: mean             # use_random_actions_for_MBAE: false (the step starts at the mean)
  # anneal_mbae is not set and use_std_avg_as_mbae_learning_rate: true: a constant step of the policy's
  # mean std (action_learning_rate: 0.5 is then never read), σ · |N(0,1)| · g/std(g)
  schedule: linear
  action_lr_init: 1.0
  action_lr_end: 1.0
  step_scale: policy_std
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
  every: 5
  lr: 1.0e-4                   # learning_rate (the reference's DYNA Adam ran at the actor's rate)
replay_buffer:
  size: 10_000                 # expereince_length
  batch_size: 32               # batch_size, value_function_batch_size
  reward_bounds: [-10.5, 10.5] # reward_bounds
  running_reward_bounds: true # keep_running_mean_std_for_scaling (reward_bounds: where they start)
  reward_discount_scale: true  # the replay memory's reward · (1 − discount_factor)
optim:
  utd_ratio: 0.125             # sim_action_per_training_update: 8 (training_updates_per_sim_action: 1)
  actor_lr: 1.0e-4             # learning_rate
  value_lr: 2.0e-4             # critic_learning_rate
network:
  actor_hidden: [64, 64, 32]   # policy_network_layer_sizes (model_type DeepNNAdaptive, no dropout)
  value_hidden: [128, 32, 16]  # critic_network_layer_sizes
  activation: tanh             # activation_type, policy_activation_type
  actor_mean_output: tanh      # last_policy_layer_activation_type
collector:
  total_frames: 2_560_000      # at most rounds · epochs · max_epoch_length = 1000 · 5 · 512
# No counterpart here: the L2 penalties critic_regularization_weight and regularization_weight (1e-5
# each; regularization_type "kl" is not the code's "KL_Divergence", so it is plain L2);
# state_normalization: variance with keep_running_mean_std_for_scaling: true for the states (the replay
# memory's state bounds follow a running mean ± 2 std of every stored transition, util/ExperienceMemory.py;
# env.obs_norm measures its statistics once, at the start; the rewards' running bounds are
# replay_buffer.running_reward_bounds; the MBAE file sets the same). Keys that do nothing in this
# off-policy A_CACLA run: additional_on-poli_trianing_updates, num_on_policy_rollouts, use_multiple_policy_updates,
# anneal_on_policy, clear_exp_mem_on_poli, GAE_lambda, use_GAE, kl_divergence_threshold,
# std_entropy_weight, policy_loss_weight, train_critic_with_fd_data (read only with
# keep_seperate_fd_exp_buffer, false), give_mbae_actions_to_critic (true: the critic trains on the MBAE
# rows, as here), omega (0.0: no hand-made actions).

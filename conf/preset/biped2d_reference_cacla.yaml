# @package _global_
# The reference code's CACLA settings on the 2D biped, its CACLA baseline's file as a preset:
# `python train.py preset=biped2d_reference_cacla mbae.enabled=false`. Each value names
# the key of FracturedPlane/SMBAE's settings/biped2dImitation/CACLA/A_CACLA_PD.json it comes from, or says
# what that code did where the file leaves the key out (docs/reference/biped2d_settings.md lists both
# biped files; biped2d_reference.yaml is the MBAE file, SMBAE_GAN.json). The file trains no forward model
# (train_forward_dynamics: false), so its MBAE keys (model_based_action_omega: 0.3,
# action_learning_rate: 1.5) never ran; they are set here for the arms that do train one, and the world
# model and DYNA are the arm's, not the file's. The original ran the authors' own simulator
# ("mocapImitation2D": 80-D state, 7-D action, 256-step episodes in this file), so the episode length,
# the action bounds and the observation normalisation stay this env's.
defaults:
  - override /env: biped2d
  - _self_
preset:
  name: biped2d_reference_cacla
  env: biped2d
  algos: [cacla]
algo:
  gamma: 0.95                  # discount_factor
  std: 0.15                    # exploration_rate (of the action half-range)
  target_update: hard
  target_update_interval: 500  # steps_until_target_network_update
  # dont_use_advantage: true: A_CACLA.trainActor gives every δ > 0 row the same weight, 1 / (1 − γ):
  # classic CACLA (the MBAE file sets it too)
  weighting: none
  # only_use_exp_actions_for_poli_updates: true; A_CACLA.trainActor keeps only the exploring rows
  # (exp_actions != 0) whatever the key says: its test of the key is commented out
  actor_exploratory_only: true
exploration:
  gate: temperature            # with probability τ the Gaussian sample, else the policy mean
  # annealing_schedule: false: trainModel.py then runs τ = initial_temperature / ln(round + 2), one round
  # = 10 epochs of one episode of at most 256 steps (epochs, max_epoch_length), clamped to
  # [min_epsilon, epsilon]: τ is 1 for 16 rounds (41k frames) and 0.41 in the file's last round (1000)
  schedule: inverse_log
  initial_temperature: 2.857   # initial_temperature
  round_frames: 2560           # epochs · max_epoch_length = 10 · 256
  temperature_min: 0.25        # min_epsilon
mbae:
  p: 0.3                       # model_based_action_omega (of the exploring actions)
  gated: true                  # the reference code's MBAE is a branch of its exploring actions
  start_from: mean             # use_random_actions_for_MBAE: false (the step starts at the mean)
  # anneal_mbae: false and use_std_avg_as_mbae_learning_rate is not set: a constant step of
  # action_learning_rate in units of the action half-range
  schedule: linear
  action_lr_init: 1.5          # action_learning_rate
  action_lr_end: 1.5
  step_scale: range
  # the reference code's MBAE τ is the exploration's (read with mbae.schedule=temperature only)
  annealing_num_steps: ${exploration.annealing_num_steps}
  normalize: std               # action_grads / np.std(action_grads), the same code for every file
  random_length: true          # randomize_MBAE_action_length
  num_samples: 1               # num_mbae_steps
  value_use_target: false      # mbae_value_use_target_net is not set
  use_reward_model: true       # train_reward_predictor
world_model:
  # train_gan is not set: util/SimulationUtil.py builds the plain ForwardDynamics, and
  # use_stochastic_forward_dynamics: true makes it a Gaussian (a mean and a softplus std per state
  # dimension, trained by log-likelihood), which this schema does not have; mse is its mean, deterministic
  type: mse
  lr: 1.0e-3                   # fd_learning_rate
  reward_lr: 1.0e-3            # fd_learning_rate (the reward network's Adam uses it too)
dyna:
  every: 1                     # dyna_update_lag_steps (train_critic_on_fd_output: true)
  lr: 1.0e-4                   # learning_rate (the reference's DYNA Adam ran at the actor's rate)
replay_buffer:
  size: 10_000                 # expereince_length
  batch_size: 32               # batch_size (value_function_batch_size is not set: the same)
  reward_bounds: [0.0, 1.0]    # reward_bounds
  reward_discount_scale: true  # the replay memory's reward · (1 − discount_factor)
optim:
  utd_ratio: 0.125             # sim_action_per_training_update: 8 (training_updates_per_sim_action: 1)
  actor_lr: 1.0e-4             # learning_rate
  value_lr: 1.0e-3             # critic_learning_rate
network:
  # model_type DeepNNDropoutCritic names no layer sizes: these are its own, leaky-ReLU layers and a
  # linear mean, with dropout (dropout_p: 0.1) after the critic's first three layers, which this value
  # network does not have; the MBAE file's DeepNNAdaptive lists the same sizes
  actor_hidden: [128, 64, 32]
  value_hidden: [128, 64, 32, 16]
  activation: leaky_relu       # activation_type: leaky_rectify
  actor_mean_output: linear    # last_policy_layer_activation_type
collector:
  total_frames: 2_560_000      # at most rounds · epochs · max_epoch_length = 1000 · 10 · 256
# No counterpart here: critic_updates_per_actor_update: 2 (two critic steps, each on its own batch, per
# actor step; the MBAE file has it too); the L2 penalties critic_regularization_weight: 1e-5 and
# regularization_weight: 1e-6 (regularization_type "kl" is not the code's "KL_Divergence", so it is plain
# L2; optim.weight_decay is one value for both networks); state_normalization: given with per-dimension
# state_bounds of the authors' 80-D state (env.state_bounds is one pair for every dimension);
# clamp_actions_to_stay_inside_bounds: true (the executed action is clipped here as well). Keys that do
# nothing in this off-policy A_CACLA run: anneal_on_policy, clear_exp_mem_on_poli, num_on_policy_rollouts,
# use_multiple_policy_updates, ppo_use_seperate_nets, policy_loss_weight, std_entropy_weight,
# kl_divergence_threshold, GAE_lambda, use_GAE, omega (0.0: no hand-made actions), train_state_encoding.

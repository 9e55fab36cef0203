# @package _global_
# The reference code's CACLA settings on the 10-D particle world, the paper's own CACLA baseline:
# `python train.py preset=particle10d_reference_cacla mbae.enabled=false`. Each value names
# the key of FracturedPlane/SMBAE's settings/particleSim/CACLA/A_CACLA_10D.json it comes from, or says
# what that code did where the file leaves the key out (docs/reference/particle10d_settings.md lists
# both particle files). The file also holds MBAE keys (model_based_action_omega: 0.2,
# action_learning_rate: 0.2) that its run never used, since it trains no forward model
# (train_forward_dynamics: false); they are set here for the arms that do train one, and the world model
# and DYNA are the arm's, not the file's.
preset:
  name: particle10d_reference_cacla
  env: particle
  algos: [cacla]
algo:
  gamma: 0.8                   # discount_factor
  std: 0.1                     # exploration_rate (of the action half-range; action_bounds ±1)
  target_update: hard
  target_update_interval: 100  # steps_until_target_network_update
  # A_CACLA.trainActor weights the δ > 0 rows by δ / (1 − γ) (dont_use_advantage: false)
  weighting: td
  # only_use_exp_actions_for_poli_updates is not set, but A_CACLA.trainActor never reads it (its test sits
  # in a string literal): the greedy rows never train the actor, whatever a file says
  actor_exploratory_only: true
exploration:
  gate: temperature            # with probability τ the Gaussian sample, else the policy mean
  # annealing_schedule is not set: τ = initial_temperature / ln(round + 2), one round = 10 epochs of one
  # 100-step episode (epochs, max_epoch_length), clamped to [min_epsilon, epsilon]
  schedule: inverse_log
  initial_temperature: 1.25    # initial_temperature
  round_frames: 1000
  temperature_min: 0.35        # min_epsilon
mbae:
  p: 0.2                       # model_based_action_omega (of the exploring actions)
  gated: true                  # the reference code's MBAE is a branch of its exploring actions
  start_from: mean             # use_random_actions_for_MBAE is not set: the step starts at the mean
  # anneal_mbae and use_std_avg_as_mbae_learning_rate are not set: a constant step of
  # action_learning_rate in units of the action half-range
  schedule: linear
  action_lr_init: 0.2          # action_learning_rate
  action_lr_end: 0.2
  step_scale: range
  normalize: std               # action_grads / np.std(action_grads), the same code for every file
  random_length: false         # randomize_MBAE_action_length is not set
  value_use_target: false      # mbae_value_use_target_net is not set
  use_reward_model: true       # train_reward_predictor
world_model:
  # train_gan and use_stochastic_forward_dynamics are not set: a deterministic forward model
  type: mse
  lr: 1.0e-4                   # fd_learning_rate
  reward_lr: 1.0e-4            # fd_learning_rate: the reference trains its reward network at the same rate
dyna:
  lr: 1.0e-4                   # learning_rate
replay_buffer:
  size: 10_000                 # expereince_length
  batch_size: 32               # batch_size
  reward_bounds: [-5.0, 5.0]   # reward_bounds
  reward_discount_scale: true  # the replay memory's reward · (1 − discount_factor)
env:
  state_bounds: [-8.0, 8.0]    # state_normalization: given, state_bounds
optim:
  actor_lr: 1.0e-4             # learning_rate
  value_lr: 1.0e-3             # critic_learning_rate
network:
  # model_type Deep_NN_Dropout_Critic: these sizes and activations, with dropout 0.1 after the critic's
  # first three layers, which this value network does not have
  actor_hidden: [128, 64, 32]
  value_hidden: [128, 64, 32, 16]
  activation: leaky_relu
  actor_mean_output: linear

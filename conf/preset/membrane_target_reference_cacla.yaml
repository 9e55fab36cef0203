# @package _global_
# The reference code's CACLA settings on the Membrane move-to-target task, its CACLA baseline's file as
# a preset: `python train.py preset=membrane_target_reference_cacla mbae.enabled=false`.
# Each value names the key of FracturedPlane/SMBAE's
# settings/openAIGym/Membrane/MoveToTarget/CACLA/MoveToTarget.json (data folder "Normal") it comes from,
# or says what that code did where the file leaves the key out (docs/reference/membrane_target_settings.md
# lists both files; membrane_target_reference.yaml is the MBAE file, SMBAE_GAN.json). The file trains no
# forward model (train_forward_dynamics: false), so its MBAE keys (model_based_action_omega: 0.25,
# anneal_mbae, use_std_avg_as_mbae_learning_rate) never ran; they are set here for the arms that do
# train one, and the world model and DYNA are the arm's, not the file's. The original ran robotic-drl's
# Box2D MembraneTarget-v0, which envs/membrane/ models.
defaults:
  - override /env: membrane_target
  - _self_
preset:
  name: membrane_target_reference_cacla
  env: membrane_target
  algos: [cacla]
algo:
  gamma: 0.95                  # discount_factor
  std: 0.5                     # exploration_rate (of the action half-range; action_bounds ±1)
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
  temperature_min: 0.35        # min_epsilon
  annealing_num_steps: 640_000 # rounds · epochs · max_epoch_length = 500 · 5 · 256
mbae:
  p: 0.25                      # model_based_action_omega (of the exploring actions)
  gated: true                  # the reference code's MBAE is a branch of its exploring actions
  start_from: mean             # use_random_actions_for_MBAE: false (the step starts at the mean)
  # anneal_mbae: true and use_std_avg_as_mbae_learning_rate: true: the step is
  # τ · σ · |N(0,1)| · g/std(g), τ the exploration's (action_learning_rate: 0.5 is then never read)
  schedule: temperature
  action_lr_init: 1.0
  step_scale: policy_std
  annealing_num_steps: ${exploration.annealing_num_steps}
  normalize: std               # action_grads / np.std(action_grads), the same code for every file
  random_length: true          # randomize_MBAE_action_length
  num_samples: 1               # num_mbae_steps
  value_use_target: false      # mbae_value_use_target_net is not set (the MBAE file: true)
  use_reward_model: true       # train_reward_predictor
world_model:
  type: gan                    # train_gan (train_gan_with_gaussian_noise: a noise input)
  lr: 1.0e-3                   # fd_learning_rate
  reward_lr: 1.0e-3            # fd_learning_rate (the reward network's Adam uses it too)
dyna:
  every: 5                     # dyna_update_lag_steps (train_critic_on_fd_output: true)
  lr: 1.0e-4                   # learning_rate (the reference's DYNA Adam ran at the actor's rate)
replay_buffer:
  size: 10_000                 # expereince_length
  batch_size: 32               # batch_size, value_function_batch_size
  reward_bounds: [-35.5, 5.5]  # reward_bounds
  running_reward_bounds: true # keep_running_mean_std_for_scaling (reward_bounds: where they start)
  reward_discount_scale: true  # the replay memory's reward · (1 − discount_factor)
optim:
  utd_ratio: 0.125             # sim_action_per_training_update: 8 (training_updates_per_sim_action: 1)
  actor_lr: 1.0e-4             # learning_rate
  value_lr: 2.0e-4             # critic_learning_rate
network:
  actor_hidden: [256, 128, 32] # policy_network_layer_sizes (model_type DeepNNAdaptive, no dropout)
  value_hidden: [256, 128, 32] # critic_network_layer_sizes
  activation: leaky_relu       # activation_type, policy_activation_type: leaky_rectify
  actor_mean_output: linear    # last_policy_layer_activation_type
collector:
  total_frames: 640_000        # at most rounds · epochs · max_epoch_length = 500 · 5 · 256
# No counterpart here: the L2 penalties critic_regularization_weight and regularization_weight (1e-5
# each; regularization_type "kl" is not the code's "KL_Divergence", so it is plain L2);
# state_normalization: given with per-dimension state_bounds of the Box2D task's observation
# (env.state_bounds is one pair for every dimension); keep_running_mean_std_for_scaling: true for the
# states (util/ExperienceMemory.py: their bounds follow a running mean ± 2 std of every stored
# transition; the rewards' running bounds are replay_buffer.running_reward_bounds; the MBAE file sets it
# too).
# Keys that do nothing in this off-policy A_CACLA run: additional_on-poli_trianing_updates,
# num_on_policy_rollouts, use_multiple_policy_updates, anneal_on_policy, clear_exp_mem_on_poli,
# GAE_lambda, use_GAE, kl_divergence_threshold, std_entropy_weight, policy_loss_weight,
# train_critic_with_fd_data, give_mbae_actions_to_critic (true: the critic trains on the MBAE rows, as
# here), omega (0.0: no hand-made actions).

# @package _global_
# The reference code's CACLA + MBAE scheme, shared by every <env>_reference preset: the
# choices that are the same in all of FracturedPlane/SMBAE's MBAE settings files. Each preset
# composes this file first and then sets its own file's values (γ, the std, τ's schedule, p, the
# networks, ...). Not meant to be used alone: it sets no env and no schedule lengths.
preset:
  name: reference_mbae_scheme
  algos: [cacla]
algo:
  # A_CACLA.trainActor weights the δ > 0 rows by δ / (1 − γ) where a file has dont_use_advantage: false
  # (every MBAE file but the biped's); its normalize_advantage: true is never read, so it stays off
  weighting: td
  actor_exploratory_only: true # only_use_exp_actions_for_poli_updates
  target_update: hard          # steps_until_target_network_update (the interval is per env)
exploration:
  gate: temperature            # exploration: with probability τ (epsilon · p), else the policy mean
mbae:
  gated: true                  # MBAE is a branch of the exploring actions only
  start_from: mean             # use_random_actions_for_MBAE: false (the step starts at the mean)
  annealing_num_steps: ${exploration.annealing_num_steps}
  normalize: std               # action_grads / np.std(action_grads)
  random_length: true          # randomize_MBAE_action_length
  num_samples: 1               # num_mbae_steps (1 in every file but HalfCheetah's)
world_model:
  lr: 1.0e-3                   # fd_learning_rate
dyna:
  lr: 1.0e-4                   # learning_rate (the reference's DYNA Adam ran at the actor's rate)
replay_buffer:
  size: 10_000                 # expereince_length
  batch_size: 32               # batch_size, value_function_batch_size
  reward_discount_scale: true  # the replay memory's reward · (1 − discount_factor)
optim:
  actor_lr: 1.0e-4             # learning_rate

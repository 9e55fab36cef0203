# torchrl-mbae training configuration. `python train.py --cfg job` prints the composed config.
# The env group comes last so that an env file can set its own defaults for any section;
# command-line overrides win over everything.
defaults:
  - _self_
  - algo: cacla
  - mbae: "on"
  - world_model: gan
  - logger: csv
  - env: particle

seed: 0
device: cpu
# a run directory (or its checkpoint file) to continue from: modules, optimisers, replay buffer,
# frame counter, annealing and RNG state are restored; the config is the one given now
resume: null
# a checkpoint (or run directory) whose trained modules and observation statistics initialise this
# run; optimisers, replay buffer and counters start fresh (sim-to-real transfer)
init_from: null
progress_bar: true
# torch intra-op threads; small nets run fastest on one thread
num_threads: 1

collector:
  total_frames: 300_000
  frames_per_batch: 1_000
  num_envs: 10
  # uniformly random actions before the policy takes over
  init_random_frames: 5_000

replay_buffer:
  size: 100_000
  batch_size: 256
  # write every collected batch to <run dir>/transitions/ as it arrives (for robots: nothing
  # collected is lost if the session dies); checkpoints then point at the log instead of holding
  # the buffer, and resume rebuilds the buffer from it
  transition_log: false

optim:
  # gradient steps per collected frame (the reference code: one per 8 env steps)
  utd_ratio: 0.125
  actor_lr: 1.0e-4
  value_lr: 1.0e-3
  weight_decay: 0.0
  # max gradient norm, null for none
  grad_clip: null

network:
  actor_hidden: [128, 64]
  value_hidden: [128, 64]
  activation: relu

eval:
  every_frames: 20_000
  episodes: 10
  # parallel eval envs (at most `episodes`)
  num_envs: 10

checkpoint:
  every_frames: 50_000

# DYNA (DESIGN.md §5): an extra critic step on world-model next states every `every` agent
# updates (the reference code: 5); 0 turns it off. Only with mbae=on, which trains the world model.
dyna:
  every: 5

# @package _global_
# A smoke test of the whole pipeline in a few seconds: `python train.py +experiment=smoke`.
# An experiment file (`+experiment=<name>`) is applied last, after the preset, and may set any key.
collector:
  total_frames: 400
  frames_per_batch: 200
  num_envs: 4
  init_random_frames: 200
replay_buffer:
  batch_size: 64
optim:
  utd_ratio: 0.02
eval:
  every_frames: 200
  episodes: 2
checkpoint:
  every_frames: 200
env:
  obs_norm_init_steps: 200
progress_bar: false

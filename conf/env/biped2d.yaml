# @package _global_
# Planar MuJoCo biped that imitates a reference walking cycle with PD-target actions: the paper's
# "2D PD Biped" (paper §Results, "2D Biped Imitation"; envs/biped2d.py, docs/environments.md).
# 19-D observation (including the phase), 6-D action in [-1, 1], reward in [0, 1] per step.
# Where each value comes from is noted beside it and tabulated in docs/environments.md.
env:
  name: biped2d
  backend: gym
  id: Biped2DImitation-v0
  kwargs: {}
  # the registered limit: 20 s at the 50 Hz control rate, DeepMimic's episode horizon
  max_episode_steps: 1000
  # angles, velocities and the phase's sin/cos differ in scale; the reference code normalised states
  obs_norm: true
  # random actions fall within ~1 s: about forty short episodes from random start phases
  obs_norm_init_steps: 2_000
  parallel: false
collector:
  total_frames: 1_000_000
eval:
  # up to 1000-step episodes: evaluate less often and on fewer episodes than the default
  every_frames: 50_000
  episodes: 5

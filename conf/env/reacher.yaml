# @package _global_
# Gymnasium Reacher-v5 (MuJoCo), one of the paper's Gym benchmarks (paper §Results, "Gym and
# Membrane Robot Examples"): bring a two-link arm's tip to a random target. 10-D observation,
# 2-D action in [-1, 1]. The paper gives no per-env hyperparameters; where each
# value comes from is noted beside it and tabulated in docs/environments.md.
env:
  name: reacher
  backend: gym
  id: Reacher-v5
  kwargs: {}
  # Gymnasium's own limit for Reacher-v5 (1 s at 50 Hz)
  max_episode_steps: 50
  # the reference code normalised states; positions are O(0.1), joint velocities O(10)
  obs_norm: true
  # forty random episodes
  obs_norm_init_steps: 2_000
  parallel: false
collector:
  # 4000 episodes of a short task; a fifth of the locomotion budget
  total_frames: 200_000

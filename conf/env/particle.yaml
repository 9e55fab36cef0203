# @package _global_
# N-D particle navigation (DESIGN.md §6), the paper's 10-D scalability benchmark.
env:
  name: particle
  backend: particle
  n_dims: 10
  obstacles: true
  max_episode_steps: 100
  obs_norm: true
  obs_norm_init_steps: 2_000

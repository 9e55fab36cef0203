# @package _global_
# N-D particle navigation (docs/design.md, "Environments"), the paper's 10-D scalability benchmark.
env:
  name: particle
  backend: particle
  n_dims: 10
  obstacles: true
  # append the position to the observation (not the paper's state; makes the walls observable)
  observe_position: false
  max_episode_steps: 100
  obs_norm: true
  obs_norm_init_steps: 2_000
eval:
  # 50 episodes in one batched rollout: returns are heavy-tailed (a policy that walks into a wall
  # stays there), so 10 episodes are too noisy to compare runs
  episodes: 50

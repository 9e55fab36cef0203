# @package _global_
# Gymnasium HalfCheetah-v5 (MuJoCo), one of the paper's Gym benchmarks (paper §Results, "Gym and
# Membrane Robot Examples"). 17-D observation, 6-D action in [-1, 1].
# The paper gives no per-env hyperparameters; where each value comes from is noted
# beside it and tabulated in docs/environments.md.
env:
  name: halfcheetah
  backend: gym
  id: HalfCheetah-v5
  kwargs: {}
  # Gymnasium's own limit for HalfCheetah-v5 (50 s at 20 Hz); written out so it can be overridden
  max_episode_steps: 1000
  # the reference code normalised states; joint velocities reach tens of rad/s
  obs_norm: true
  # ten episodes' worth of random steps
  obs_norm_init_steps: 10_000
  # SerialEnv: a HalfCheetah step is ~50 us, far below ParallelEnv's inter-process overhead
  parallel: false
collector:
  # the customary 1M-step budget on Gymnasium MuJoCo tasks
  total_frames: 1_000_000
eval:
  # 1000-step episodes: evaluate less often and on fewer episodes than the default
  every_frames: 50_000
  episodes: 5

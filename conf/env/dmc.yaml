# @package _global_
# A DeepMind Control Suite task through TorchRL's DMControlEnv; cheetah-run by default. Not in the
# paper: the dm_control counterpart of HalfCheetah, for users who work with the suite. Any task
# runs with env.domain=<domain> env.task=<task> (e.g. env.domain=walker env.task=walk); the
# observation keys are concatenated into "observation". Where each value comes from is noted
# beside it and tabulated in docs/environments.md.
env:
  name: dmc
  backend: dmc
  domain: cheetah
  task: run
  # passed to DMControlEnv, e.g. frame_skip
  kwargs: {}
  # dm_control's 10 s limit for cheetah-run at its 0.01 s control step; other tasks may differ
  max_episode_steps: 1000
  obs_norm: true
  # ten episodes' worth of random steps
  obs_norm_init_steps: 10_000
  # SerialEnv: a cheetah step is cheap next to ParallelEnv's inter-process overhead
  parallel: false
collector:
  # the customary 1M-step budget for dm_control state-based tasks
  total_frames: 1_000_000
eval:
  # 1000-step episodes: evaluate less often and on fewer episodes than the default
  every_frames: 50_000
  episodes: 5

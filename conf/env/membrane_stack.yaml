# @package _global_
# Membrane robot, stack one box on the other (MuJoCo; docs/design.md, "Environments", docs/membrane.md).
# 20-D observation (with the boxes' face angles), 5-D action; terminates when stacked at rest.
env:
  name: membrane_stack
  backend: gym
  id: MembraneStack-v1
  kwargs:
    # std of the Gaussian noise on every observation entry (model units: cm, cm/s); the env's
    # default, written out so that it can be overridden: env.kwargs.obs_noise_std=0
    obs_noise_std: 0.01
  # the paper's episode length; the gym registration truncates at the same step
  max_episode_steps: 256
  # observations mix positions (0-27 u) and velocities (tens of u/s): normalise them
  obs_norm: true
  # about 8 random episodes (random play almost never stacks, so episodes run to 256 steps)
  obs_norm_init_steps: 2_048
  parallel: false
collector:
  # the same budget as membrane_target; on MembraneStack-v0's reward a 600k-frame CACLA run stacked in
  # 18 % of 50 evaluation episodes, zero actions in 16 % (docs/membrane.md)
  total_frames: 1_000_000

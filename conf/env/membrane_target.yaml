# @package _global_
# Membrane robot, move-to-target (MuJoCo; docs/design.md, "Environments", docs/membrane.md): juggle a light ball
# to a random target with five velocity-commanded pins. 16-D observation, 5-D action.
env:
  name: membrane_target
  backend: gym
  id: MembraneTarget-v0
  kwargs:
    # std of the Gaussian noise on the measured observation entries (model units: cm, cm/s);
    # the env's default, written out so that it can be overridden: env.kwargs.obs_noise_std=0
    obs_noise_std: 0.01
  # the paper's episode length (5.12 s at 50 Hz); the gym registration truncates at the same step
  max_episode_steps: 256
  # observations mix positions (0-27 u) and velocities (tens of u/s): normalise them
  obs_norm: true
  # 8 random episodes, enough to see pin and ball velocities over their range
  obs_norm_init_steps: 2_048
  parallel: false
collector:
  # about 17 minutes on one shared core; the eval return still rises slowly at the end
  total_frames: 1_000_000

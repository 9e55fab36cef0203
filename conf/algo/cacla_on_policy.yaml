# @package _global_
# On-policy CACLA (the paper's appendix): CACLALoss on the batch just collected only, no replay; the
# advantage is TD(λ), which on a collector's trajectories is GAE(λ) (docs/learners.md).
# ON-POLICY (num_epochs full-batch steps per collected batch; the replay buffer only feeds the world model).
# Exploration: the Gaussian policy's own sample, then MBAE on top of it (mbae.enabled).
# MBAE's value: the critic V(s').
# Defaults: the CACLA ones (the reference code's, docs/design.md, "Learning"), with PPO's GAE λ and batch.
algo:
  name: cacla_on_policy
  gae_lambda: 0.95
  num_epochs: 10
collector:
  frames_per_batch: 2_000
  init_random_frames: 0
dyna:
  # the on-policy critic has no target network for DYNA's step
  every: 0

# @package _global_
# On-policy CACLA (the paper's appendix): CACLALoss on the batch just collected only, no replay; the
# advantage is TD(λ), which on a collector's trajectories is GAE(λ) (docs/learners.md).
# ON-POLICY (num_epochs full-batch steps per collected batch; the replay buffer only feeds the world model).
# Exploration: the Gaussian policy's own sample, then MBAE on top of it (mbae.enabled).
# MBAE's value: the critic V(s').
# Defaults: the CACLA ones (the reference code's, docs/design.md, "Learning"), with PPO's GAE λ and batch;
# its algo keys are CACLAOnPolicyConfig's (torchrl_mbae/pipeline/config/learners.py).
defaults:
  - /algo_schema@algo: cacla_on_policy
  - _self_
collector:
  frames_per_batch: 2_000
  init_random_frames: 0
dyna:
  # the on-policy critic has no target network for DYNA's step
  every: 0

# @package _global_
# PPO (Schulman et al. 2017) with TorchRL's ClipPPOLoss and GAE: ON-POLICY (each collected batch is
# used for num_epochs epochs of minibatches, then dropped; the replay buffer only feeds the world model).
# Exploration: the Gaussian policy's own sample, then MBAE on top of it (mbae.enabled); the stored
# log-probability is then recomputed for the action actually taken (BehaviourLogProb).
# MBAE's value: the critic V(s').
# Defaults: TorchRL's sota-implementations/ppo/config_mujoco.yaml (and ppo/utils_mujoco.py for the
# networks, ppo_mujoco.py for normalize_advantage=True). Not taken: the learning-rate annealing, Adam's
# eps=1e-5, and the TanhNormal policy (ours keeps log-probabilities finite at the bounds). Its algo keys
# are PPOConfig's (torchrl_mbae/pipeline/config/learners.py).
defaults:
  - /algo_schema@algo: ppo
  - _self_
optim:
  actor_lr: 3.0e-4
  value_lr: 3.0e-4
network:
  actor_hidden: [64, 64]
  value_hidden: [64, 64]
  activation: tanh
collector:
  frames_per_batch: 2_048
  # sota runs one env; 8 batched envs of 256 steps make the same 2048-frame batch
  num_envs: 8
  init_random_frames: 0
dyna:
  # PPO's critic has no target network for DYNA's step
  every: 0

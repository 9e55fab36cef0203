# @package _global_
# The authors' base-learner settings for membrane_target:
#   python train.py +experiment=membrane_target_reference   (mbae.enabled=false for CACLA alone)
# Facts from FracturedPlane/SMBAE settings/openAIGym/Membrane/MoveToTarget/CACLA/MoveToTarget.json
# (docs/reference/membrane_target_settings.md); each comment names the original key. MBAE's own
# keys wait for the exploration scheme of issue 9.
# the MBAE file differs in std (0.25) and value_lr (1e-4).
defaults:
  - override /env: membrane_target
algo:
  gamma: 0.95  # discount_factor
  std: 0.5  # exploration_rate, read as the Gaussian std per action half-range
  # A_CACLA's actor step is TD-weighted (hobj's reading of A_CACLA.py); it also learns from
  # exploratory actions only, which exploratory_only=true gives once the collector records them
  weighting: td
  target_update_interval: 200  # steps_until_target_network_update
network:
  actor_hidden: [256, 128, 32]  # policy_network_layer_sizes
  value_hidden: [256, 128, 32]  # critic_network_layer_sizes
  activation: leaky_relu  # activation_type
optim:
  actor_lr: 1.0e-4  # learning_rate
  value_lr: 2.0e-4  # critic_learning_rate
replay_buffer:
  batch_size: 32  # batch_size
  size: 10_000  # expereince_length
collector:
  total_frames: 640_000  # at most rounds x epochs x max_epoch_length

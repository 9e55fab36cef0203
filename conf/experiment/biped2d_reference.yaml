# @package _global_
# The authors' base-learner settings for biped2d:
#   python train.py +experiment=biped2d_reference   (mbae.enabled=false for CACLA alone)
# Facts from FracturedPlane/SMBAE settings/biped2dImitation/CACLA/A_CACLA_PD.json
# (docs/reference/biped2d_settings.md); each comment names the original key. MBAE's own
# keys wait for the exploration scheme of issue 9.
# A_CACLA_PD.json gives no layer sizes; the MBAE file's are
# [128, 64, 32] / [128, 64, 32, 16], used here for both.
defaults:
  - override /env: biped2d
algo:
  gamma: 0.95  # discount_factor
  std: 0.15  # exploration_rate, read as the Gaussian std per action half-range
  # A_CACLA's actor step is TD-weighted (hobj's reading of A_CACLA.py); it also learns from
  # exploratory actions only, which exploratory_only=true gives once the collector records them
  weighting: td
  target_update_interval: 500  # steps_until_target_network_update
network:
  actor_hidden: [128, 64, 32]  # policy_network_layer_sizes
  value_hidden: [128, 64, 32, 16]  # critic_network_layer_sizes
  activation: leaky_relu  # activation_type
optim:
  actor_lr: 1.0e-4  # learning_rate
  value_lr: 1.0e-3  # critic_learning_rate
replay_buffer:
  batch_size: 32  # batch_size
  size: 10_000  # expereince_length
collector:
  total_frames: 2_560_000  # at most rounds x epochs x max_epoch_length

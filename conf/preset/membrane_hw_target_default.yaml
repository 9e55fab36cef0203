# @package _global_
# env=membrane_hw_target's preset: membrane_target's, so that a policy trained there loads here.
defaults:
  - membrane_target_default
  - _self_
preset:
  name: membrane_hw_target_default
  env: membrane_hw_target

# @package _global_
# env=membrane_hw_target's preset: none, as membrane_target's, so that a policy trained there loads here.
defaults:
  - none
  - _self_

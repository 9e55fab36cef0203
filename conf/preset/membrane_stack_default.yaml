# @package _global_
# env=membrane_stack's preset: none; CACLA's defaults are not tuned for this task (docs/membrane.md).
defaults:
  - none
  - _self_

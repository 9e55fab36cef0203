# @package _global_
# env=membrane_target's preset: none. CACLA's defaults learn this task as they are: a 1M-frame run goes from
# about -340 (random actions) to about +800 (docs/membrane.md).
defaults:
  - none
  - _self_

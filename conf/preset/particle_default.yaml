# @package _global_
# env=particle's preset: the reference code's CACLA + MBAE settings (particle10d_reference), the best
# setting measured on this env (docs/results.md, "10-D particle world"); `preset=none` drops it.
defaults:
  - particle10d_reference
  - _self_

# @package _global_
# CACLA (van Hasselt & Wiering): its algo keys and their defaults, the paper's reference code's, are
# CACLAConfig's (torchrl_mbae/pipeline/config/learners.py; docs/design.md, "Learning")
defaults:
  - /algo_schema@algo: cacla
  - _self_

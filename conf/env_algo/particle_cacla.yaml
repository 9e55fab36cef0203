# @package _global_
# CACLA's settings on the particle world: the reference code's, the particle10d_reference preset,
# the best MBAE setting measured (docs/results.md, "Three settings, five seeds"). Hydra's
# specialising pattern: conf/config.yaml selects env_algo=<env>_<algo> when such a file exists;
# `~env_algo` on the command line drops it, for the schema's defaults.
defaults:
  - /experiment/particle10d_reference
  - _self_

# @package _global_
# env=dmc's preset: CACLA's settings on a dm_control task (docs/environments.md, "Defaults and where they
# come from"); `preset=none` drops them, and another learner runs at its own defaults with it.
preset:
  name: dmc_default
  env: dmc
  algos: [cacla]
network:
  # as for halfcheetah: SAC's sizes, benchmarked in docs/design.md, "Platform facts"
  actor_hidden: [256, 256]
  value_hidden: [256, 256]

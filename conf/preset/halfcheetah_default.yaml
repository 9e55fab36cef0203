# @package _global_
# env=halfcheetah's preset: CACLA's settings on HalfCheetah (docs/environments.md, "Defaults and where
# they come from"); `preset=none` drops them, and another learner runs at its own defaults with it.
preset:
  name: halfcheetah_default
  env: halfcheetah
  algos: [cacla]
network:
  # the hidden sizes SAC used on every MuJoCo task, and that docs/design.md, "Platform facts" benchmarks
  actor_hidden: [256, 256]
  value_hidden: [256, 256]

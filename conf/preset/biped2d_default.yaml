# @package _global_
# env=biped2d's preset: CACLA's settings on the 2D biped (docs/environments.md, "Defaults and where they
# come from"); `preset=none` drops them, and another learner runs at its own defaults with it.
preset:
  name: biped2d_default
  env: biped2d
  algos: [cacla]
algo:
  # DeepMimic's discount for motion imitation (Peng et al. 2018); the paper does not state one
  gamma: 0.95
network:
  # as for the other 6-actuator locomotion tasks: SAC's sizes, benchmarked in docs/design.md, "Platform facts"
  actor_hidden: [256, 256]
  value_hidden: [256, 256]

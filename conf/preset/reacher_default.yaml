# @package _global_
# env=reacher's preset: CACLA's settings on Reacher (docs/environments.md, "Defaults and where they come
# from"); `preset=none` drops them, and another learner runs at its own defaults with it.
preset:
  name: reacher_default
  env: reacher
  algos: [cacla]
algo:
  # dense reward (minus the distance) and 50-step episodes: an effective horizon of 20 steps covers
  # a reach and keeps the critic's targets small; the paper does not state a discount
  gamma: 0.95

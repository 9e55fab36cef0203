# @package _global_
# env=membrane_target's preset: CACLA's defaults, which learn this task as they are (a 1M-frame run goes from
# about -340, random actions, to about +800: docs/membrane.md), and, when MBAE is on, decoupled scoring: a second
# critic scores the actions for the actor, so that MBAE's choice of actions does not bias the δ that trains the
# actor towards them. It was the best of the remedy screen (docs/results.md, "Screens": final IQM 613 against plain
# MBAE's 486 and CACLA's 404, 3 seeds at 300k frames); the three-arm protocol on held-out seeds is to confirm it.
# mbae=off leaves CACLA as it is; preset=none drops both.
defaults:
  - none
  - _self_
preset:
  name: membrane_target_default
  env: membrane_target
  algos: [cacla]
algo:
  decoupled_scoring: ${mbae.enabled}

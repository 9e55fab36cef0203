# A screen of the remedies for the critic's optimism about MBAE's actions, on the Membrane target at its defaults
# (what `python train.py env=membrane_target` runs): 3 seeds each, trained as one seed batch a variant.
#   python -m torchrl_mbae.experiments.protocol docs/results/membrane_target_screen/protocol.yaml --runs <runs> --jobs 1
# Written before any of its runs. Each variant changes one thing in the MBAE arm; the two plain arms are the
# baselines. The trust region's bound (1 policy std a component) was chosen before any run.
name: membrane_target_screen
common: [env=membrane_target, collector.total_frames=300000, eval.every_frames=25000]
arms:
  cacla: [mbae.enabled=false]
  cacla_mbae: [mbae.enabled=true]
  # a second critic scores the actions for the actor; MBAE and DYNA climb the first
  cacla_mbae_decoupled: [mbae.enabled=true, algo.decoupled_scoring=true]
  # MBAE's, the Gaussian and the greedy rows train the actor by their shares of the batch
  cacla_mbae_balanced: [mbae.enabled=true, algo.balance_row_groups=true]
  # no component of MBAE's step beyond one policy std
  cacla_mbae_trust: [mbae.enabled=true, mbae.max_step=1.0]
settings:
  defaults: []
tuning_seeds: [0, 1, 2]
heldout_seeds: []
last_k: 3
early_up_to: 100000
seeds_per_run: 3

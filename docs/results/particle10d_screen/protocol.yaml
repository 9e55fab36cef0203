# A screen of the remedies for the critic's optimism about MBAE's actions, on the 10-D particle world at the
# reference preset (what `python train.py` runs), where MBAE helps: a remedy must not undo that. 3 seeds each,
# trained as one seed batch a variant.
#   python -m torchrl_mbae.experiments.protocol docs/results/particle10d_screen/protocol.yaml --runs <runs> --jobs 1
# Written before any of its runs, with the same variants as docs/results/membrane_target_screen/protocol.yaml.
name: particle10d_screen
common: [preset=particle10d_reference, collector.total_frames=300000, eval.every_frames=10000]
arms:
  cacla: [mbae.enabled=false]
  cacla_mbae: [mbae.enabled=true]
  cacla_mbae_decoupled: [mbae.enabled=true, algo.decoupled_scoring=true]
  cacla_mbae_balanced: [mbae.enabled=true, algo.balance_row_groups=true]
  cacla_mbae_trust: [mbae.enabled=true, mbae.max_step=1.0]
settings:
  reference: []
tuning_seeds: [0, 1, 2]
heldout_seeds: []
last_k: 3
early_up_to: 100000
seeds_per_run: 3

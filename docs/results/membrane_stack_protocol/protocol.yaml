# The Membrane stack task, three arms, each tuned by the same search and reported on held-out seeds:
# python -m torchrl_mbae.experiments.protocol docs/results/membrane_stack_protocol/protocol.yaml --runs <runs> --jobs 2
# Written before any of its runs. Its collector.total_frames wins over each preset's own; the
# presets' annealing lengths stay their files'. The budget, 500k frames, is 39 % of the reference MBAE
# file's 1,000 rounds of 5 episodes of 256 steps (1.28M frames) and 39 % of its CACLA file's, the same
# 1.28M.
name: membrane_stack
common: [collector.total_frames=500000, eval.every_frames=25000]
# the arms differ in these keys alone: the models and DYNA (mbae.enabled), and the nudge (mbae.p > 0)
arms:
  cacla: [mbae.enabled=false]
  cacla_models: [mbae.enabled=true, mbae.p=0]
  cacla_mbae: [mbae.enabled=true]
# the search, the same for every arm: the env's defaults, the reference code's CACLA file
# (Stack2.json) and its MBAE file (SMBAE_GAN_Worked.json); the MBAE arm keeps each setting's own p
settings:
  defaults: ['env=membrane_stack']
  reference_cacla: ['preset=membrane_stack_reference_cacla']
  reference_mbae: ['preset=membrane_stack_reference']
tuning_seeds: [0, 1, 2]
heldout_seeds: [100, 101, 102, 103, 104]
# a run's final score: the mean of its last 3 evaluations (450k-500k frames)
last_k: 3
# learning speed: a run's mean evaluation up to this frame (the area under its curve), fixed in advance
early_up_to: 175000
# the tuning seeds train as one seed batch a setting, and the held-out seeds as one batch (num_seeds): a batch gave
# the statistics of separate runs in the checks of docs/guide.md, "How a batch compares with separate runs"
seeds_per_run: 5

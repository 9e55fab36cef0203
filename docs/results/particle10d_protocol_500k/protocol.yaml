# The 10-D particle world at the reference MBAE file's own budget, 500k frames (500 rounds of 1,000; its CACLA file's
# is 1M): the same arms, search and seeds as particle10d_protocol/protocol.yaml, whose 300k runs it continues in
# their own run directories (a larger collector.total_frames continues a finished run), from the same commit:
# python -m torchrl_mbae.experiments.protocol docs/results/particle10d_protocol_500k/protocol.yaml --runs <that protocol's runs> --jobs 2
# The selection is made again on the tuning seeds at 500k. Written before any of its runs.
# Those run directories were lost with their machine before this ran: on a fresh one the runs start from frame 0
# (a worktree of 7c1c115 and its venv), about 15 core-hours, and their first 300k frames should repeat the committed
# 300k curves (a run is deterministic for its seed on one machine; `cmp` of the eval CSVs up to 300k checks it).
name: particle10d_500k
common: [collector.total_frames=500000, eval.every_frames=10000]
# the arms differ in these keys alone: the models and DYNA (mbae.enabled), and the nudge (mbae.p > 0)
arms:
  cacla: [mbae.enabled=false]
  cacla_models: [mbae.enabled=true, mbae.p=0]
  cacla_mbae: [mbae.enabled=true]
# the search, the same for every arm: the schema's defaults, the reference code's CACLA file
# (A_CACLA_10D.json) and its MBAE file (SMBAE_GAN_10D.json); the MBAE arm keeps each setting's own p
settings:
  defaults: ['~env_algo']
  reference_cacla: ['~env_algo', '+experiment=particle10d_reference_cacla']
  reference_mbae: ['~env_algo', '+experiment=particle10d_reference']
tuning_seeds: [0, 1, 2]
heldout_seeds: [100, 101, 102, 103, 104, 105, 106, 107, 108, 109]
# a run's final score: the mean of its last 3 evaluations (480k-500k frames)
last_k: 3
# learning speed: a run's mean evaluation up to this frame (the area under its curve), fixed in advance
early_up_to: 100000

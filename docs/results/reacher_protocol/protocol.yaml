# Reacher, three arms, each tuned by the same search and reported on held-out seeds:
# python -m torchrl_mbae.experiments.protocol docs/results/reacher_protocol/protocol.yaml --runs <runs> --jobs 2
# Written before any of its runs. Its collector.total_frames wins over each preset's own; the
# presets' annealing lengths stay their files'. The budget, 200k frames, is 16 % of the reference MBAE
# file's 500 rounds of 10 episodes of 256 steps (1.28M frames) and 16 % of its CACLA file's, the same
# 1.28M. The reference CACLA file trains the forward model and takes MBAE actions itself
# (conf/preset/reacher_reference_cacla.yaml); here its setting is one point of the search, as the
# others.
name: reacher
common: [collector.total_frames=200000, eval.every_frames=10000]
# the arms differ in these keys alone: the models and DYNA (mbae.enabled), and the nudge (mbae.p > 0)
arms:
  cacla: [mbae.enabled=false]
  cacla_models: [mbae.enabled=true, mbae.p=0]
  cacla_mbae: [mbae.enabled=true]
# the search, the same for every arm: the env's defaults, the reference code's CACLA file
# (CACLA_RoboSchoolReacher-v1.json) and its MBAE file (SMBAE_GAN.json); the MBAE arm keeps each setting's own p
settings:
  defaults: ['env=reacher']
  reference_cacla: ['preset=reacher_reference_cacla']
  reference_mbae: ['preset=reacher_reference']
tuning_seeds: [0, 1, 2]
heldout_seeds: [100, 101, 102, 103, 104]
# a run's final score: the mean of its last 3 evaluations (180k-200k frames)
last_k: 3
# learning speed: a run's mean evaluation up to this frame (the area under its curve), fixed in advance
early_up_to: 70000
# the tuning seeds train as one seed batch a setting, and the held-out seeds as one batch (num_seeds): a batch gave
# the statistics of separate runs in the checks of docs/guide.md, "How a batch compares with separate runs"
seeds_per_run: 5

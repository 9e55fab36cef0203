# HalfCheetah, three arms, each tuned by the same search and reported on held-out seeds:
# python -m torchrl_mbae.experiments.protocol docs/results/halfcheetah_protocol/protocol.yaml --runs <runs> --jobs 2
# Written before any of its runs. Its collector.total_frames wins over each preset's own; the
# presets' annealing lengths stay their files'. The budget, 300k frames, is 12 % of the reference MBAE
# file's 1,000 rounds of 5 episodes of 512 steps (2.56M frames) and 12 % of its CACLA file's, the same
# 2.56M. The CACLA file composes the same config as the MBAE file (the two differ only in keys this
# schema maps alike; conf/preset/halfcheetah_reference_cacla.yaml), so one setting, reference, stands
# for both.
name: halfcheetah
common: [collector.total_frames=300000, eval.every_frames=25000]
# the arms differ in these keys alone: the models and DYNA (mbae.enabled), and the nudge (mbae.p > 0)
arms:
  cacla: [mbae.enabled=false]
  cacla_models: [mbae.enabled=true, mbae.p=0]
  cacla_mbae: [mbae.enabled=true]
# the search, the same for every arm: the env's defaults, and the reference code's CACLA file
# (RoboschoolHalfCheetah-v1.json), which is its MBAE file (SMBAE_GAN.json) here; the MBAE arm keeps its p
settings:
  defaults: ['env=halfcheetah']
  reference: ['preset=halfcheetah_reference']
tuning_seeds: [0, 1, 2]
heldout_seeds: [100, 101, 102, 103, 104, 105, 106, 107, 108, 109]
# a run's final score: the mean of its last 3 evaluations (250k-300k frames)
last_k: 3
# learning speed: a run's mean evaluation up to this frame (the area under its curve), fixed in advance
early_up_to: 100000
# seeds train as seed batches (num_seeds) of at most 5: the tuning seeds as one batch a setting, the held-out seeds
# as two, so that each job fits in one working session of the machine that runs it (a job that has not landed is
# lost when the machine is wiped). A batch gave the statistics of separate runs in the checks of docs/guide.md,
# "How a batch compares with separate runs". Set to 5 (from 10) before any run of this protocol.
seeds_per_run: 5

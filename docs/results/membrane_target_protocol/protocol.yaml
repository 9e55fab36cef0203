# Membrane move-to-target, three arms, each tuned by the same search and reported on held-out seeds:
# python -m torchrl_mbae.experiments.protocol docs/results/membrane_target_protocol/protocol.yaml --runs <runs> --jobs 2
# Written before any of its runs. Its collector.total_frames wins over each preset's own; the
# presets' annealing lengths stay their files'. The budget, 300k frames, is 47 % of the reference MBAE
# file's 500 rounds of 5 episodes of 256 steps (640k frames) and 47 % of its CACLA file's, the same
# 640k.
name: membrane_target
common: [collector.total_frames=300000, eval.every_frames=25000]
# the arms differ in these keys alone: the models and DYNA (mbae.enabled), and the nudge (mbae.p > 0)
arms:
  cacla: [mbae.enabled=false]
  cacla_models: [mbae.enabled=true, mbae.p=0]
  cacla_mbae: [mbae.enabled=true]
# the search, the same for every arm: the env's defaults, those with decoupled scoring (the remedy screens' best,
# membrane_target_screen/protocol.yaml; added before any run of this protocol, and written out in both settings,
# since the env's preset turns it on with MBAE alone and the arms must differ in MBAE alone), the reference code's
# CACLA file (MoveToTarget.json) and its MBAE file (SMBAE_GAN.json); the MBAE arm keeps each setting's own p.
# The reference presets scale rewards by the original's running rule itself (replay_buffer.running_reward_bounds:
# mean ± 2 std of every reward stored, from the files' starting [-35.5, 5.5]); with those bounds fixed the preset's
# CACLA arm did not learn (membrane_target_diagnosis/protocol.yaml: -160.7, against 231.7 with the rule's value on a
# random-action sample fixed, candidate 1). Until the running rule existed, this file fixed that sample's
# [-4.6, 2.5] here; no run of it had started when the settings became the presets as they are.
settings:
  defaults: ['env=membrane_target', 'algo.decoupled_scoring=false']
  defaults_decoupled: ['env=membrane_target', 'algo.decoupled_scoring=true']
  reference_cacla: ['preset=membrane_target_reference_cacla']
  reference_mbae: ['preset=membrane_target_reference']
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

# The 10-D particle world, three arms, with the remedy that the screen (particle10d_screen/protocol.yaml) ranked
# first, decoupled scoring, added to the search: does the particle world's result still hold with it, and does it
# help MBAE or any learner? python -m torchrl_mbae.experiments.protocol
# docs/results/particle10d_remedy_protocol/protocol.yaml --runs <runs> --jobs 2
# Written before any of its runs. The search is particle10d_protocol/protocol.yaml's (in today's config names),
# plus one setting named before any run, given to every arm alike: decoupled scoring is a CACLA option (a second
# critic scores the actions for the actor), so a gain of the MBAE arm with it could be a gain of CACLA's. Fresh
# held-out seeds, 200-209: seeds 100-109 gave the result that sent this project looking for remedies.
name: particle10d_remedy
common: [collector.total_frames=300000, eval.every_frames=10000]
# the arms differ in these keys alone: the models and DYNA (mbae.enabled), and the nudge (mbae.p > 0)
arms:
  cacla: [mbae.enabled=false]
  cacla_models: [mbae.enabled=true, mbae.p=0]
  cacla_mbae: [mbae.enabled=true]
# the schema's defaults, the reference code's CACLA file (A_CACLA_10D.json), its MBAE file (SMBAE_GAN_10D.json),
# and that file with decoupled scoring; the MBAE arm keeps each setting's own p
settings:
  defaults: [preset=none]
  reference_cacla: [preset=particle10d_reference_cacla]
  reference_mbae: [preset=particle10d_reference]
  reference_mbae_decoupled: [preset=particle10d_reference, algo.decoupled_scoring=true]
tuning_seeds: [0, 1, 2]
heldout_seeds: [200, 201, 202, 203, 204, 205, 206, 207, 208, 209]
# a run's final score: the mean of its last 3 evaluations (280k-300k frames)
last_k: 3
# learning speed: a run's mean evaluation up to this frame (the area under its curve), fixed in advance
early_up_to: 100000
# the tuning seeds train as one seed batch a setting, and the held-out seeds as one batch (num_seeds)
seeds_per_run: 10

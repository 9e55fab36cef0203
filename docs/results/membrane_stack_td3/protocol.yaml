# TD3, and TD3 + MBAE, on the Membrane stack at TD3's own defaults (algo=td3: TorchRL's, 256-wide networks), one
# seed a process, for 400k frames, on 5 seeds no choice has seen. Two questions: does TD3 give a policy that stacks
# from the task's own starts in half the evaluation episodes, and does MBAE's nudge change that? Every evaluation
# (50 episodes) runs on the task's starts, and a run's score is the share of them that end stacked at rest
# (eval/terminated); zero actions end stacked from 10 of 100 starts (docs/diagnostics.md).
#   python -m torchrl_mbae.experiments.protocol docs/results/membrane_stack_td3/protocol.yaml --runs <runs> --jobs 1
# Written before any of its runs. membrane_stack_learners/protocol.yaml trains TD3 with 128-wide networks as one seed
# batch of 3 (seeds 0-2), which fits one working session of a machine that may be wiped; at 320k frames its seeds
# stood at 0.36, 0.42 and 0.46. A 256-wide seed batch on seeds 0-2 had reached 0.34, 0.46 and 0.56 at 200k before
# it was lost, unlanded, at 21 frames/s a seed: seeds 0-2 chose the width, so this screen runs seeds 100-104.
# One seed a process runs 256-wide TD3 at 72-85 updates/s (utd 1) on a quiet core (a 9,000-frame probe:
# `python train.py env=membrane_stack algo=td3 mbae.enabled=false collector.total_frames=9000
# collector.init_random_frames=3000 eval.every_frames=0 eval.episodes=1 checkpoint.every_frames=0`), so 400k frames
# take about 1.5 hours on a quiet core, and each seed fits one session; with MBAE (the cGAN world model) 128-wide TD3
# ran 49-58 updates/s, about 2 hours for 400k frames.
# No models-only arm (mbae.p=0): TD3 runs no DYNA (algo=td3 sets dyna.every=0), so with p=0 the world and reward
# models train and nothing the learner sees changes: that arm would be td3 on other random streams, at 2 hours a seed.
# The nudge here is td3_mbae against td3. The arms run in order: td3's 5 seeds first.
name: membrane_stack_td3
common: [env=membrane_stack, algo=td3, collector.total_frames=400000, eval.every_frames=40000, eval.episodes=50]
arms:
  td3: [mbae.enabled=false]
  td3_mbae: [mbae.enabled=true]
settings:
  defaults: []
tuning_seeds: [100, 101, 102, 103, 104]
heldout_seeds: []
scalar: terminated
# the last 3 evaluations, 320k-400k frames: 150 episodes a run
last_k: 3
early_up_to: 160000
seeds_per_run: 1

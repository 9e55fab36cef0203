# TD3 on the Membrane stack at TorchRL's own defaults for it (algo=td3: 256-wide networks), one seed a process, for
# 400k frames: does it give a policy that stacks from the task's own starts in half the evaluation episodes? Every
# evaluation (50 episodes) runs on the task's starts, and a run's score is the share of them that end stacked at rest
# (eval/terminated); zero actions end stacked from 10 of 100 starts (docs/diagnostics.md).
#   python -m torchrl_mbae.experiments.protocol docs/results/membrane_stack_td3/protocol.yaml --runs <runs> --jobs 1
# Written before any of its runs. membrane_stack_learners/protocol.yaml trains TD3 with 128-wide networks as one seed
# batch of 3, which fits one working session of a machine that may be wiped; at 320k frames its seeds stood at
# 0.36, 0.42 and 0.46. A 256-wide seed batch had reached 0.34, 0.46 and 0.56 at 200k before it was lost, unlanded, at
# 21 frames/s a seed. One seed a process runs 256-wide TD3 at 72-85 updates/s (utd 1) on a quiet core (a 9,000-frame
# probe: `python train.py env=membrane_stack algo=td3 mbae.enabled=false collector.total_frames=9000
# collector.init_random_frames=3000 eval.every_frames=0 eval.episodes=1 checkpoint.every_frames=0`), so 400k frames
# take about 1.5 hours on a quiet core, and each seed fits one session.
name: membrane_stack_td3
common: [env=membrane_stack, mbae.enabled=false, collector.total_frames=400000, eval.every_frames=40000,
         eval.episodes=50]
arms:
  td3: [algo=td3]
settings:
  defaults: []
tuning_seeds: [0, 1, 2]
heldout_seeds: []
scalar: terminated
# the last 3 evaluations, 320k-400k frames: 150 episodes a run
last_k: 3
early_up_to: 160000
seeds_per_run: 1

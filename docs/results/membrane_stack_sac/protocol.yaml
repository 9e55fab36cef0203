# SAC on the Membrane stack, at TorchRL's own defaults: does it give a policy that stacks from the task's starts? 3
# seeds, trained as one seed batch; every evaluation (50 episodes) runs on the task's own starts, and a run's score is
# the share of them that end stacked at rest (eval/terminated). Zero actions end stacked from 10 of 100 starts
# (docs/diagnostics.md). The arm was membrane_stack_learners/protocol.yaml's, beside TD3, and moved here before any
# of its runs, so that the particle world's remedy protocol runs first; it runs from that screen's commit.
#   python -m torchrl_mbae.experiments.protocol docs/results/membrane_stack_sac/protocol.yaml --runs <runs> --jobs 1
name: membrane_stack_sac
common: [env=membrane_stack, mbae.enabled=false, collector.total_frames=500000, eval.every_frames=50000,
         eval.episodes=50]
arms:
  sac: [algo=sac]
settings:
  defaults: []
tuning_seeds: [0, 1, 2]
heldout_seeds: []
scalar: terminated
# the last 3 evaluations, 400k-500k frames: 150 episodes a run
last_k: 3
early_up_to: 200000
seeds_per_run: 3

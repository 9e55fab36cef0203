# Other learners on the Membrane stack: does TD3, at TorchRL's own defaults, give a policy that stacks from
# the task's starts? 3 seeds each, trained as one seed batch a learner; every evaluation (50 episodes) runs on the
# task's own starts, and a run's score is the share of them that end stacked at rest (eval/terminated). Zero
# actions end stacked from 10 of 100 starts (docs/diagnostics.md); the curriculum screen
# (membrane_stack_screen/protocol.yaml) asks the same of CACLA with nearer starts.
#   python -m torchrl_mbae.experiments.protocol docs/results/membrane_stack_learners/protocol.yaml --runs <runs> --jobs 1
# Written before any of its runs. SAC was an arm here too; it moved to membrane_stack_sac/protocol.yaml before any
# SAC run, when TD3 measured 21 frames/s a seed (a seed batch of 3 × 500k: about 6.5 hours), so that the particle
# world's remedy protocol runs before it.
name: membrane_stack_learners
common: [env=membrane_stack, mbae.enabled=false, collector.total_frames=500000, eval.every_frames=50000,
         eval.episodes=50]
arms:
  td3: [algo=td3]
settings:
  defaults: []
tuning_seeds: [0, 1, 2]
heldout_seeds: []
scalar: terminated
# the last 3 evaluations, 400k-500k frames: 150 episodes a run
last_k: 3
early_up_to: 200000
seeds_per_run: 3

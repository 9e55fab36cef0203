# A start-state curriculum on the Membrane stack: does training from starts near a stack give a policy that stacks
# from the task's own starts? CACLA at the env's defaults, 3 seeds each, trained as one seed batch a variant; every
# evaluation (50 episodes) runs on the task's own starts, and a run's score is the share of them that end stacked
# at rest (eval/terminated). Zero actions end stacked from 10 of 100 starts (docs/diagnostics.md).
#   python -m torchrl_mbae.experiments.protocol docs/results/membrane_stack_screen/protocol.yaml --runs <runs> --jobs 1
# Written before any of its runs.
name: membrane_stack_screen
common: [env=membrane_stack, mbae.enabled=false, collector.total_frames=500000, eval.every_frames=50000, eval.episodes=50]
arms:
  cacla: []
  # box 1 starts within 2 u of box 0 (on or beside a stack), and within 6 u (beside it, a box side and a half)
  cacla_near2: ['+env.kwargs.start_offset=2.0', '+eval.env_kwargs.start_offset=null']
  cacla_near6: ['+env.kwargs.start_offset=6.0', '+eval.env_kwargs.start_offset=null']
settings:
  defaults: []
tuning_seeds: [0, 1, 2]
heldout_seeds: []
scalar: terminated
# the last 3 evaluations, 400k-500k frames: 150 episodes a run
last_k: 3
early_up_to: 200000
seeds_per_run: 3

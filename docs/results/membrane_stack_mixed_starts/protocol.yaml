# Mixed starts on the Membrane stack: does training on starts near a stack for a share of episodes, and on the
# task's own starts for the rest, give a policy that stacks from the task's own starts? The start-state curriculum
# alone did not (membrane_stack_screen: near 2 u, 0.16, level with plain CACLA's 0.14): it never trained on the
# starts it was evaluated on. CACLA at the env's defaults, 3 seeds each, trained as one seed batch a variant; every
# evaluation (50 episodes) runs on the task's own starts, and a run's score is the share of them that end stacked at
# rest (eval/terminated). Zero actions end stacked from 10 of 100 starts (docs/diagnostics.md).
#   python -m torchrl_mbae.experiments.protocol docs/results/membrane_stack_mixed_starts/protocol.yaml --runs <runs> --jobs 1
# Written before any of its runs.
name: membrane_stack_mixed_starts
common: [env=membrane_stack, mbae.enabled=false, collector.total_frames=500000, eval.every_frames=50000, eval.episodes=50]
arms:
  cacla: []
  # box 1 starts within 2 u of box 0 in half of the episodes, and in a quarter of them
  cacla_mixed_half: ['+env.kwargs.start_offset=2.0', '+env.kwargs.start_offset_share=0.5', '+eval.env_kwargs.start_offset=null']
  cacla_mixed_quarter: ['+env.kwargs.start_offset=2.0', '+env.kwargs.start_offset_share=0.25', '+eval.env_kwargs.start_offset=null']
settings:
  defaults: []
tuning_seeds: [0, 1, 2]
heldout_seeds: []
scalar: terminated
# the last 3 evaluations, 400k-500k frames: 150 episodes a run
last_k: 3
early_up_to: 200000
seeds_per_run: 3

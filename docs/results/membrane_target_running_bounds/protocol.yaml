# The Membrane target's reference preset with the original's running reward bounds (docs/membrane.md, "The target
# task against the authors' originals"): the diagnosis found the fixed [-35.5, 5.5] bounds the main reason the
# preset did not learn, and measured their stand-in, the running rule's value on a random-action sample
# ([-4.6, 2.5], fixed). The preset now runs the rule itself (replay_buffer.running_reward_bounds=true); this
# measures it, for both arms, beside that stand-in, 3 seeds each, trained as one seed batch an arm.
#   python -m torchrl_mbae.experiments.protocol docs/results/membrane_target_running_bounds/protocol.yaml --runs <runs> --jobs 1
# Written before any of its runs.
name: membrane_target_running_bounds
common: [preset=membrane_target_reference, collector.total_frames=300000, eval.every_frames=25000]
arms:
  cacla: [mbae.enabled=false]
  cacla_mbae: [mbae.enabled=true]
  # the diagnosis' candidate 1 again, from this commit: the same code path, so its curves should repeat
  cacla_sample_bounds: [mbae.enabled=false, replay_buffer.running_reward_bounds=false,
                        'replay_buffer.reward_bounds=[-4.6,2.5]']
settings:
  reference: []
tuning_seeds: [0, 1, 2]
heldout_seeds: []
last_k: 3
early_up_to: 100000
seeds_per_run: 3

# Why CACLA does not learn the Membrane target at the reference preset (docs/membrane.md, "The target task
# against the authors' originals"): the preset's CACLA arm, and that arm with one candidate changed at a time,
# 3 seeds each, trained as one seed batch a candidate.
#   python -m torchrl_mbae.experiments.protocol docs/results/membrane_target_diagnosis/protocol.yaml --runs <runs> --jobs 1
# Written before any of its runs; the candidates are the hypotheses of docs/membrane.md, numbered as there.
name: membrane_target_diagnosis
common: [preset=membrane_target_reference, mbae.enabled=false, collector.total_frames=300000, eval.every_frames=25000]
arms:
  cacla: []
  # 1: the reward bounds of the sample's mean ± 2 std, the original's running rule, for the fixed [-35.5, 5.5]
  cacla_reward_bounds: ['replay_buffer.reward_bounds=[-4.6,2.5]']
  # 2: the original's distance term (178.2 times this task's), with the bounds of candidate 1's rule measured on
  # it (8 episodes of random actions, gym seeds 0-7: mean -91.1, std 129.2), evaluated on this task's reward
  # (both samples: python -m research.membrane_reward_sample --weights 1.0 178.2)
  cacla_reward_shape: ['+env.kwargs.distance_weight=178.2', 'replay_buffer.reward_bounds=[-349.5,167.4]',
                       '+eval.env_kwargs.distance_weight=1.0']
  # 3: the defaults' horizon
  cacla_gamma099: [algo.gamma=0.99]
  # 4: fewer, larger actor steps: the defaults' batch, and every action exploring
  cacla_batch256: [replay_buffer.batch_size=256]
  # 5: every action exploring (the filter on exploratory rows and MBAE's gating, off in this arm, are then moot,
  # and the config refuses them with this gate)
  cacla_gate_always: [exploration.gate=always, algo.actor_exploratory_only=false, mbae.gated=false]
  # 6: the original's pin speed per unit of exploration
  cacla_std1: [algo.std=1.0]
settings:
  reference: []
tuning_seeds: [0, 1, 2]
heldout_seeds: []
last_k: 3
early_up_to: 100000
seeds_per_run: 3

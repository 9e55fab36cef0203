# The sections of docs/results.md that `python -m torchrl_mbae.experiments.report` regenerates from the
# committed curves. Each names its protocol file and the commit every one of its runs must have run on a
# clean checkout (null: not run yet). Budgets are in frames.
document: ../results.md
headline: ../../README.md
sections:
  particle10d:
    title: 10-D particle world
    protocol: particle10d_protocol/protocol.yaml
    commit: 7c1c115159655eeecced3585a0f9b968e7a0a1b2
    reference_frames: 500000          # the reference MBAE file's 500 rounds of 1,000 frames
    random_return: -182.4             # docs/results/particle_reference.json, 200 episodes
    reference: {return: -3.7, label: proportional controller}
  particle10d_500k:
    title: 10-D particle world at 500k frames
    protocol: particle10d_protocol_500k/protocol.yaml
    commit: null                      # to run from 7c1c115, the 300k section's commit, whose runs it continues
    reference_frames: 500000
    random_return: -182.4
    reference: {return: -3.7, label: proportional controller}
  particle10d_remedy:
    title: 10-D particle world with decoupled scoring searched
    protocol: particle10d_remedy_protocol/protocol.yaml
    commit: 4c426a424d62b6fe53ce826750f6921fddd57725
    reference_frames: 500000
    random_return: -182.4
    reference: {return: -3.7, label: proportional controller}
  biped2d:
    title: 2D biped imitation
    protocol: biped2d_protocol/protocol.yaml
    commit: null
    reference_frames: 2560000
  halfcheetah:
    title: HalfCheetah-v5
    protocol: halfcheetah_protocol/protocol.yaml
    commit: null
    reference_frames: 2560000
  membrane_target:
    title: Membrane move-to-target
    protocol: membrane_target_protocol/protocol.yaml
    commit: 4c426a424d62b6fe53ce826750f6921fddd57725
    reference_frames: 640000
  reacher:
    title: Reacher-v5
    protocol: reacher_protocol/protocol.yaml
    commit: null
    reference_frames: 1280000
  membrane_stack:
    title: Membrane stack
    protocol: membrane_stack_protocol/protocol.yaml
    commit: null
    reference_frames: 1280000
# Screens: variants on a few seeds at one setting, before a protocol confirms the best (their blocks sit in
# the Membrane section). Random actions: docs/membrane.md (Membrane target, 50 episodes) and particle_reference.json.
screens:
  membrane_target_screen:
    title: Remedies on the Membrane target
    protocol: membrane_target_screen/protocol.yaml
    commit: a1eb5a370a79c41ed9aca5fe6d1063d0e6e5743f
    baselines: [cacla, cacla_mbae]
    random_return: -328.0
  particle10d_screen:
    title: Remedies on the 10-D particle world
    protocol: particle10d_screen/protocol.yaml
    commit: a1eb5a370a79c41ed9aca5fe6d1063d0e6e5743f
    baselines: [cacla, cacla_mbae]
    random_return: -182.4
  membrane_target_diagnosis:
    title: The Membrane target's reference preset, one candidate at a time
    protocol: membrane_target_diagnosis/protocol.yaml
    commit: d7440de8ddaa2f466eaca5b7f5a33debcf963ff2
    baselines: [cacla]
    random_return: -328.0
  membrane_target_running_bounds:
    title: The Membrane target's reference preset with the original's running reward bounds
    protocol: membrane_target_running_bounds/protocol.yaml
    commit: 05366beaf90f36b0eb48e5269200aced1eb61e6d
    baselines: [cacla_sample_bounds, cacla]
    random_return: -328.0
  membrane_stack_screen:
    title: A start-state curriculum on the Membrane stack
    protocol: membrane_stack_screen/protocol.yaml
    commit: ef3d2bf94425f3975d87f2bac97951820e5e7d26
    baselines: [cacla]
    random_return: 0.10               # zero actions' share of starts that end stacked
  membrane_stack_learners:
    title: TD3 on the Membrane stack
    protocol: membrane_stack_learners/protocol.yaml
    commit: 4c426a424d62b6fe53ce826750f6921fddd57725
    baselines: [td3_128]
    random_return: 0.10               # zero actions' share of starts that end stacked
  membrane_stack_td3:
    title: TD3 and TD3 + MBAE at TD3's own defaults on the Membrane stack, one seed a process
    protocol: membrane_stack_td3/protocol.yaml
    commit: 4c426a424d62b6fe53ce826750f6921fddd57725
    baselines: [td3]
    random_return: 0.10               # zero actions' share of starts that end stacked
  membrane_stack_sac:
    title: SAC on the Membrane stack
    protocol: membrane_stack_sac/protocol.yaml
    commit: 4c426a424d62b6fe53ce826750f6921fddd57725
    baselines: []
    random_return: 0.10               # zero actions' share of starts that end stacked
  membrane_stack_mixed_starts:
    title: Mixed curriculum and task starts on the Membrane stack
    protocol: membrane_stack_mixed_starts/protocol.yaml
    commit: 1c33a2657cdca866d471845c021b65130707ada0
    baselines: [cacla]
    random_return: 0.10               # zero actions' share of starts that end stacked

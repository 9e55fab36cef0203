# Other learners on the Membrane stack: does TD3, at TorchRL's own defaults, give a policy that stacks from
# the task's starts? 3 seeds each, trained as one seed batch a learner; every evaluation (50 episodes) runs on the
# task's own starts, and a run's score is the share of them that end stacked at rest (eval/terminated). Zero
# actions end stacked from 10 of 100 starts (docs/diagnostics.md); the curriculum screen
# (membrane_stack_screen/protocol.yaml) asks the same of CACLA with nearer starts.
#   python -m torchrl_mbae.experiments.protocol docs/results/membrane_stack_learners/protocol.yaml --runs <runs> --jobs 1
# Written before any of its runs. SAC was an arm here too; it moved to membrane_stack_sac/protocol.yaml before any
# SAC run, when TD3 measured 21 frames/s a seed (a seed batch of 3 × 500k: about 6.5 hours), so that the particle
# world's remedy protocol runs before it.
# That 256-wide batch reached 0.34/0.46/0.56 of its episodes stacked at 200k frames (zero actions: 0.10-0.16), and
# was lost with its machine before it landed. Since then (before any run landed) this file trains TD3 with 128-wide
# networks, at 60 frames/s a seed (a 5,000-frame probe, `python train.py env=membrane_stack algo=td3
# mbae.enabled=false num_seeds=3 network.actor_hidden=[128,128] network.value_hidden=[128,128] ...`), for 400k
# frames: about 2 hours, so that the batch lands within one working session of a machine that may be wiped.
name: membrane_stack_learners
common: [env=membrane_stack, mbae.enabled=false, collector.total_frames=400000, eval.every_frames=40000,
         eval.episodes=50]
arms:
  td3_128: [algo=td3, 'network.actor_hidden=[128,128]', 'network.value_hidden=[128,128]']
settings:
  defaults: []
tuning_seeds: [0, 1, 2]
heldout_seeds: []
scalar: terminated
# the last 3 evaluations, 320k-400k frames: 150 episodes a run
last_k: 3
early_up_to: 160000
seeds_per_run: 3

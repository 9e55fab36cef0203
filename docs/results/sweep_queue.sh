#!/bin/bash
# The background sweeps of docs/results.md (issue 10's paper panels, issue 13's other learners): two workers
# take (name, arm, seed) jobs from a queue, in order, and run each with torchrl_mbae.experiments.sweep.
# Running this again is safe: the queue is rebuilt, finished runs are skipped and unfinished ones resume
# from their checkpoints (the frame budget is not part of a run's directory, so a larger one continues it).
# A run whose curve has landed (LANDED/<name>/curves/<arm>_seed<seed>.csv; LANDED defaults to the folder of
# this script) is not queued, so that a fresh machine, with DIR lost, runs only what has not landed; a run
# that finishes copies its curve there, into the working tree, to be committed.
#   CHECKOUT=<a checkout with its .venv> DIR=<where out/, runs/, logs/ go> bash docs/results/sweep_queue.sh
# DRY_RUN=1 prints the queue and starts nothing.
# The queue's CHECKOUT since 2026-12-18 is 2fb5465 with ebf0dff cherry-picked onto it (then 4d0751f; rebuilt on a
# fresh machine by `git worktree add --detach <dir> 2fb5465 && git -C <dir> cherry-pick ebf0dff`, then a venv).
set -e
: "${CHECKOUT:?the checkout to run, with its .venv}" "${DIR:?where out/, runs/ and logs/ go}"
LANDED=${LANDED:-$(cd "$(dirname "$0")" && pwd)}
mkdir -p "$DIR/logs"
queue="$DIR/queue"
: > "$queue"
job() {  # name arm seed frames extra-overrides [commit]: one run, from CHECKOUT or from that commit's own
         # worktree and venv ($DIR/checkouts/<commit>, made by the first job that needs it)
  [ -e "$LANDED/$1/curves/${2%%=*}_seed$3.csv" ] && return
  echo "$1 $2 $3 collector.total_frames=$4$5 $6" >> "$queue"
}
add() {  # name base arm-overrides frames extra-overrides seeds...: per seed, the MBAE arm <base>_mbae_gan and
         # the base learner's arm <base> (the same overrides and mbae=off)
  local name=$1 base=$2 arm=$3 frames=$4 extra=$5; shift 5
  for seed in "$@"; do
    job "$name" "${base}_mbae_gan=$arm" "$seed" "$frames" "$extra"
    job "$name" "$base=$arm,mbae=off" "$seed" "$frames" "$extra"
  done
}
# issue 13: TD3 on HalfCheetah with sota's noise (env=halfcheetah sets algo.std=0.2); its seed 0 without
# MBAE is the anchor against the TD3 paper's curves (docs/results.md)
# MBAE's step sizes for TD3 and SAC (conf/algo/td3.yaml: the reference's, measured in TD3's noise std), named
# here because the queue's checkout predates them in conf/algo/{td3,sac}.yaml (at its 1 -> 0.1 of the half-range
# the step was ~2.5 on the particle world's [-1, 1]^10 box; SAC's seed 0 ran so, as sac_mbae_gan_range)
OFF_POLICY_MBAE_STEP="mbae.action_lr_init=0.1,mbae.action_lr_end=0.01"
TD3_HALFCHEETAH="algo=td3,env=halfcheetah,algo.std=0.1,$OFF_POLICY_MBAE_STEP"
reference() {  # env frames extra-overrides seeds...: CACLA with and without MBAE, the env's reference preset
  local env=$1; shift
  add "$env" cacla "+experiment=${env}_reference" "$@"
}
# issue 10: the cheap envs' five seeds, then three seeds of each costly env, then their last two.
# MembraneStack-v0's runs (runs/membrane_stack, `reference membrane_stack 500000 ...`) ran from checkout 0636a07, with
# this script as at 9c2db8a; MembraneStack-v1 (the reward that makes a stack at rest worth ending on) runs as membrane_stack_v1.
STACK_V1=(membrane_stack_v1 cacla +experiment=membrane_stack_reference 500000 ",eval.every_frames=25000")
reference reacher 200000 "" 0 1 2 3 4
reference membrane_target 300000 "" 0 1 2 3 4
for env in halfcheetah biped2d; do reference $env 300000 ",eval.every_frames=25000" 0 1 2; done
job td3_halfcheetah "td3=$TD3_HALFCHEETAH,mbae=off" 0 100000 ",eval.every_frames=10000"
# the reference preset's seed 0 ended at zero actions' level on v1 too; on v0 the pipeline's defaults
# (γ 0.99, 128-64 networks) had stacked in many episodes at 200k-250k frames before unlearning it
STACK_V1_DEFAULTS=(membrane_stack_v1_defaults cacla env=membrane_stack 500000 ",eval.every_frames=25000")
add "${STACK_V1_DEFAULTS[@]}" 0
for env in halfcheetah biped2d; do reference $env 300000 ",eval.every_frames=25000" 3 4; done
add "${STACK_V1_DEFAULTS[@]}" 1 2 3 4
# issue 11 (d): CACLA with delta from one plain critic call (e2b3ade) against the commit before it (2fb5465), 5 seeds
# each (the committed reference-preset CACLA curves, from f0e20a7, are not reproduced by 2fb5465: docs/results.md)
for seed in 0 1 2 3 4; do job particle_cacla_td_error cacla=mbae=off "$seed" 300000 "" e2b3ade; done
for seed in 0 1 2 3 4; do job particle_cacla_td_error cacla_before=mbae=off "$seed" 300000 "" 2fb5465; done
# issue 11 (b): the default `python train.py` (the particle world's reference preset) against the same with the
# world and reward models trained every 8th update on 256 rows instead of every update on the replay's 32 (as many
# transitions per frame): (b) 0.57 against 0.39 on the quiet machine (every 4th on 128: 0.54, every 2nd on 64: 0.45)
for seed in 0 1 2 3 4; do
  job particle_wm_batches cacla_mbae_gan=mbae=on "$seed" 300000 ""
  job particle_wm_batches cacla_mbae_gan_wm_every8=world_model.every=8,world_model.batch_size=256 "$seed" 300000 ""
done
# issue 11 (a, c): mbae.compile=true (98454aa: the whole exploring step in one graph) against the default arm above;
# 35c2684 is that commit cherry-picked onto this queue's checkout (4d0751f), so that the arms differ only in compile
for seed in 0 1 2 3 4; do
  job particle_mbae_compile cacla_mbae_gan_compile=mbae=on,mbae.compile=true "$seed" 300000 "" 35c2684
done
# issue 13: the appendix's learners on the particle world (their sota or reference defaults, 300k frames)
add ppo_particle ppo algo=ppo 300000 "" 0 1 2 3 4
add cacla_on_policy_particle cacla_on_policy algo=cacla_on_policy 300000 "" 0 1 2 3 4
# issue 13: SAC and TD3 on the particle world, 100k frames (a TD3 or SAC update costs ~16 ms here), the shorter
# runs first; then TD3 with and without MBAE on HalfCheetah, at the 100k frames this machine allows for ten runs
# (an hour each, so they checkpoint every 10k frames: a run cut off by a session's end resumes where it was)
HOURLY_CHECKPOINTS=",checkpoint.every_frames=10000"
add sac_particle sac "algo=sac,$OFF_POLICY_MBAE_STEP" 100000 "$HOURLY_CHECKPOINTS" 0 1 2
# PPO + MBAE at the TD3/SAC step sizes: PPO's std starts at the whole half-range, so at the reference's 1 -> 0.1
# of it the mean ||delta|| was ~1, ten times CACLA's; a second MBAE arm against the landed ppo_particle arms
for seed in 0 1 2 3 4; do job ppo_particle "ppo_mbae_gan_small_step=algo=ppo,$OFF_POLICY_MBAE_STEP" "$seed" 300000 ""; done
add td3_particle td3 "algo=td3,$OFF_POLICY_MBAE_STEP" 100000 "$HOURLY_CHECKPOINTS" 0
# TD3's seed 0 unlearned like SAC's (stuck at the walls, docs/results.md): one run of it with the walls observable,
# to tell the hidden wall penalty from the learner; then HalfCheetah, whose TD3 baseline is anchored, before the
# particle world's other four seeds
job td3_particle_observe_position "td3=algo=td3,$OFF_POLICY_MBAE_STEP,env.observe_position=true,mbae=off" 0 100000 \
    "$HOURLY_CHECKPOINTS"
# and one with the reference particle preset's gamma 0.8: its critic overestimated by ~300 at gamma 0.99, and a shorter
# horizon bounds how far an overestimate can compound
job td3_particle_gamma08 "td3=algo=td3,$OFF_POLICY_MBAE_STEP,algo.gamma=0.8,mbae=off" 0 100000 "$HOURLY_CHECKPOINTS"
add td3_halfcheetah td3 "$TD3_HALFCHEETAH" 100000 ",eval.every_frames=10000$HOURLY_CHECKPOINTS" 0 1 2 3 4
add td3_particle td3 "algo=td3,$OFF_POLICY_MBAE_STEP" 100000 "$HOURLY_CHECKPOINTS" 1 2 3 4
# neither visible walls nor gamma 0.8 made TD3 learn the particle world; one run with three times sota's noise std,
# so that its critic sees a wider spread of actions at each state to take its action slope from
job td3_particle_std03 "td3=algo=td3,$OFF_POLICY_MBAE_STEP,algo.std=0.3,mbae=off" 0 100000 "$HOURLY_CHECKPOINTS"
# td3_particle's seed-0 checkpoints were lost with a machine: its two runs again under their own name, to check that
# a fixed seed gives the landed curves again, and to measure the critic's action slope along training from the
# checkpoints that docs/results/keep_checkpoints.sh keeps
add td3_particle_seed0_again td3 "algo=td3,$OFF_POLICY_MBAE_STEP" 100000 "$HOURLY_CHECKPOINTS" 0
# issue 10 (resolved), last so that issue 13's runs come first: the Membrane target at the pipeline's own
# defaults, where CACLA learned (+721 at 350k, membrane.md); the reference preset did not in 300k frames
add membrane_target_defaults cacla env=membrane_target 400000 "" 0 1 2 3 4
# issue 10: the reference preset's seed 0 on MembraneStack-v1 (its start-by-start JSONs are in membrane_stack_v1/);
# its curves were not committed, so a fresh machine runs it again, last
add "${STACK_V1[@]}" 0
[ -n "$DRY_RUN" ] && { cat "$queue"; exit 0; }
source "$(dirname "$0")/checkout_of.sh"
worker() {
  while true; do
    job=$(flock "$queue.lock" bash -c "head -1 '$queue'; sed -i 1d '$queue'")
    [ -z "$job" ] && break
    read -r env arm seed overrides commit <<< "$job"
    arm_name=${arm%%=*}
    if [ -n "$commit" ]; then code=$(checkout_of "$CHECKOUT" "$DIR" "$commit") || { echo "$(date -u +%FT%T) FAILED $job (no checkout)"; continue; }
    else code=$CHECKOUT; fi
    cd "$code"
    common=(); IFS=, read -ra parts <<< "$overrides"; for o in "${parts[@]}"; do common+=(--override "$o"); done
    echo "$(date -u +%FT%T) START $job"
    .venv/bin/python -m torchrl_mbae.experiments.sweep --out "$DIR/out/$env" --runs "$DIR/runs/$env" \
        --arm "$arm" --seeds "$seed" "${common[@]}" > "$DIR/logs/$env.$arm_name.$seed.log" 2>&1 \
        && mkdir -p "$LANDED/$env/curves" && cp "$DIR/out/$env/curves/${arm_name}_seed$seed.csv" "$LANDED/$env/curves/" \
        && echo "$(date -u +%FT%T) END $job" || echo "$(date -u +%FT%T) FAILED $job"
  done
}
worker > "$DIR/worker1.log" 2>&1 &
sleep 20  # the two runs' starts apart
worker > "$DIR/worker2.log" 2>&1 &
wait

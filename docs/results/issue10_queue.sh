#!/bin/bash
# Issue 10's sweep (docs/results.md, "The paper's other panels"): two workers take (env, arm, seed) jobs
# from a queue, in order, and run each with torchrl_mbae.experiments.sweep. Running this again is safe:
# the queue is rebuilt, finished runs are skipped and unfinished ones resume from their checkpoints.
#   CHECKOUT=<a checkout with its .venv> DIR=<where out/, runs/, logs/ go> bash docs/results/issue10_queue.sh
set -e
: "${CHECKOUT:?the checkout to run, with its .venv}" "${DIR:?where out/, runs/ and logs/ go}"
mkdir -p "$DIR/logs"
queue="$DIR/queue"
: > "$queue"
add() {  # name arm-overrides frames extra-overrides seeds...: the MBAE arm and its CACLA arm (mbae=off)
  local name=$1 arm=$2 frames=$3 extra=$4; shift 4
  for seed in "$@"; do
    echo "$name cacla_mbae_gan=$arm $seed collector.total_frames=$frames$extra" >> "$queue"
    echo "$name cacla=$arm,mbae=off $seed collector.total_frames=$frames$extra" >> "$queue"
  done
}
reference() {  # env frames extra-overrides seeds...: the env's reference preset
  local env=$1; shift
  add "$env" "+experiment=${env}_reference" "$@"
}
# the cheap envs' five seeds, then three seeds of each costly env, then their last two
reference reacher 200000 "" 0 1 2 3 4
reference membrane_target 300000 "" 0 1 2 3 4
for seeds in "0 1 2" "3 4"; do
  reference membrane_stack 500000 ",eval.every_frames=25000" $seeds
  reference halfcheetah 300000 ",eval.every_frames=25000" $seeds
  reference biped2d 300000 ",eval.every_frames=25000" $seeds
done
# the Membrane target at the pipeline's own defaults, where CACLA learned (+721 at 350k, membrane.md);
# the reference preset did not learn it in 300k frames
add membrane_target_defaults env=membrane_target 400000 "" 0 1 2 3 4
worker() {
  cd "$CHECKOUT"
  while true; do
    job=$(flock "$queue.lock" bash -c "head -1 '$queue'; sed -i 1d '$queue'")
    [ -z "$job" ] && break
    read -r env arm seed overrides <<< "$job"
    common=(); IFS=, read -ra parts <<< "$overrides"; for o in "${parts[@]}"; do common+=(--override "$o"); done
    echo "$(date -u +%FT%T) START $job"
    .venv/bin/python -m torchrl_mbae.experiments.sweep --out "$DIR/out/$env" --runs "$DIR/runs/$env" \
        --arm "$arm" --seeds "$seed" "${common[@]}" > "$DIR/logs/$env.${arm%%=*}.$seed.log" 2>&1 \
        && echo "$(date -u +%FT%T) END $job" || echo "$(date -u +%FT%T) FAILED $job"
  done
}
worker > "$DIR/worker1.log" 2>&1 &
sleep 20  # the two runs' starts apart
worker > "$DIR/worker2.log" 2>&1 &
wait

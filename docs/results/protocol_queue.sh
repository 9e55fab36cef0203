#!/bin/bash
# Runs protocols one after another, each from the commit that docs/results/report.yaml names for its section, so
# that a fresh machine (its worktrees, venvs and unlanded runs gone) starts again with one command per worker:
#   DIR=/work/sweeps bash docs/results/protocol_queue.sh membrane_target_protocol particle10d_remedy_protocol ...
# Each argument is a folder of docs/results/ holding a protocol.yaml. For each, the commit's checkout is
# $DIR/checkouts/<commit> (made with `git worktree add --detach` and a venv the first time), its runs are
# $DIR/runs/<folder> and its log $DIR/logs/<folder>.log; the driver runs with --jobs $JOBS (default 1) --commit,
# so each landed seed batch is committed to this checkout at once. A protocol whose commit is null is refused in
# one line (set it in report.yaml when its first run starts); one that another driver is running is waited for,
# then run again (which only skips what landed). Run one queue per core, or one queue with JOBS=<cores> to give
# each protocol in turn every core. RESULTS=<a checkout's docs/results> lets a copy of this script run (bash reads
# a script as it runs, so the checkout's can be edited meanwhile); copy checkout_of.sh beside it.
set -e
: "${DIR:?where checkouts/, runs/ and logs/ go}"
results=${RESULTS:-$(cd "$(dirname "$0")" && pwd)}
repo=$(git -C "$results" rev-parse --show-toplevel)
jobs=${JOBS:-1}
[[ "$jobs" =~ ^[1-9][0-9]*$ ]] || { echo "protocol_queue: JOBS=$jobs: must be a positive integer (runs at a time)" >&2; exit 2; }
mkdir -p "$DIR/checkouts" "$DIR/runs" "$DIR/logs"

commit_of() {  # folder -> the commit report.yaml names for the section or screen whose protocol is in it
  python3 - "$results/report.yaml" "$1" <<'EOF'
import re, sys
# report.yaml's entries are "protocol: <folder>/protocol.yaml" followed by "commit: <hash or null>"
text = open(sys.argv[1]).read()
match = re.search(rf"protocol: {re.escape(sys.argv[2])}/protocol\.yaml\s*\n\s*commit: (\S+)", text)
print(match.group(1) if match else "")
EOF
}

source "$(dirname "$0")/checkout_of.sh"

for folder in "$@"; do
  protocol="$results/$folder/protocol.yaml"
  [ -f "$protocol" ] || { echo "protocol_queue: no $protocol" >&2; exit 2; }
  commit=$(commit_of "$folder")
  case "$commit" in
    "") echo "protocol_queue: report.yaml names no section with protocol $folder/protocol.yaml" >&2; exit 2 ;;
    null) echo "protocol_queue: $folder has commit null in report.yaml; set the commit it is to run from" >&2; exit 2 ;;
  esac
  while pgrep -f "experiments.protocol $protocol" > /dev/null; do sleep 60; done
  checkout=$(checkout_of "$repo" "$DIR" "$commit")
  echo "$(date -u +%FT%T) $folder from $commit" >> "$DIR/logs/queue.log"
  (cd "$checkout" && .venv/bin/python -m torchrl_mbae.experiments.protocol "$protocol" --runs "$DIR/runs/$folder" \
      --jobs "$jobs" --commit >> "$DIR/logs/$folder.log" 2>&1) \
    || echo "$(date -u +%FT%T) $folder: the driver exited with an error ($DIR/logs/$folder.log)" >> "$DIR/logs/queue.log"
done

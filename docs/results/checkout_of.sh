# Sourced by protocol_queue.sh and sweep_queue.sh. checkout_of REPO DIR COMMIT prints DIR/checkouts/COMMIT: a
# detached worktree of REPO at COMMIT with its own venv, made the first time (also where the worktree came back
# without its venv), under a lock, so that queues started together make it once. pip's output goes to
# DIR/logs/venv_COMMIT.log.
checkout_of() {
  local repo=$1 dir=$2 commit=$3
  local code="$dir/checkouts/$commit"
  mkdir -p "$dir/checkouts" "$dir/logs"
  flock "$dir/checkouts/.lock" bash -c "[ -x '$code/.venv/bin/python' ] || {
      { [ -d '$code' ] || git -C '$repo' worktree add --force --detach '$code' '$commit' > /dev/null; } \
      && python3 -m venv '$code/.venv' && '$code/.venv/bin/pip' install -q -e '$code' > '$dir/logs/venv_$commit.log' 2>&1; }" \
    >&2 && echo "$code"
}

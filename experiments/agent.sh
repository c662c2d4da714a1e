#!/usr/bin/env bash
# The agent's README figures (issue 21): each line's episodes go to runs/evaluate/<config>/,
# its metric JSON lines to runs/evaluate/<name>.metrics.jsonl. Re-running resumes.
# Usage: bash experiments/agent.sh [STEP ...]   (default: every step, in order)
# The full valid_seen run is the oracle's (820 episodes, the issue's speed goal). The other
# oracle rows take an evenly spaced 200 (SUBSET=0 runs the whole split: about 1 h per 800
# episodes on the quiet 2-core machine); `oracle_sub` scores the full run on those 200 (for
# w/o AEP and goal-only beside it). escape's valid_seen row takes 80 episodes, the other
# escape and gt-masks rows 40 (ESCAPE_EPISODES=N changes them all; 0: the whole split).
set -u
cd "$(dirname "$0")/.."
out=runs/evaluate
mkdir -p "$out"
run() {   # name, then escape evaluate's arguments
    local name=$1; shift
    echo "== $name: escape evaluate $* ($(date -u +%FT%TZ))"
    /usr/bin/time -f "%e s wall" escape evaluate "$@" --json > "$out/$name.metrics.jsonl" \
        || echo "!! $name failed"
}
n=${SUBSET:-200}; sub=(); [ "$n" != 0 ] && sub=(--episodes "$n")
m=${ESCAPE_EPISODES:-40}; few=(); [ "$m" != 0 ] && few=(--episodes "$m")
m80=${ESCAPE_EPISODES:-80}; few80=(); [ "$m80" != 0 ] && few80=(--episodes "$m80")
steps=${*:-"expert oracle oracle_sub noaep dev expert_dev goal goal_dev gt escape gt_dev escape_dev"}
for s in $steps; do
    case $s in
    expert)     run expert-valid_seen --split valid_seen --expert ;;
    expert_dev) run expert-dev_unseen --split dev_unseen --expert ;;
    oracle)     run oracle-valid_seen --split valid_seen --perception oracle --batch 16 --resume ;;
    oracle_sub) run oracle-sub-valid_seen --split valid_seen --perception oracle "${sub[@]}" --batch 16 \
                    --reuse runs/evaluate/valid_seen-oracle-steps-parser-s0 --resume ;;
    noaep)      run oracle-noaep-valid_seen --split valid_seen --perception oracle --no-aep "${sub[@]}" --batch 16 --resume ;;
    dev)        run oracle-dev_unseen --split dev_unseen --perception oracle "${sub[@]}" --batch 16 --resume ;;
    goal)       run oracle-goal-valid_seen --split valid_seen --perception oracle --instructions goal "${sub[@]}" --batch 16 --resume ;;
    goal_dev)   run oracle-goal-dev_unseen --split dev_unseen --perception oracle --instructions goal "${sub[@]}" --batch 16 --resume ;;
    gt)         run gt-masks-valid_seen --split valid_seen --perception gt-masks "${few[@]}" --batch 8 --resume ;;
    escape)     run escape-valid_seen --split valid_seen --perception escape "${few80[@]}" --batch 8 --resume ;;
    gt_dev)     run gt-masks-dev_unseen --split dev_unseen --perception gt-masks "${few[@]}" --batch 8 --resume ;;
    escape_dev) run escape-dev_unseen --split dev_unseen --perception escape "${few[@]}" --batch 8 --resume ;;
    *) echo "unknown step $s" ;;
    esac
done

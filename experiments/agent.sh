#!/usr/bin/env bash
# The agent's README figures (issue 21): each line's episodes go to runs/evaluate/<name>/,
# its metric JSON lines to runs/evaluate/<name>.metrics.jsonl. Re-running resumes.
# Usage: bash experiments/agent.sh [STEP ...]   (default: every step, in order)
# Every row runs on the whole split unless SUBSET=N (the oracle rows but the full valid_seen
# one take N evenly spaced episodes; `oracle_sub` then scores the full run on those N) or
# ESCAPE_EPISODES=N (the escape, gt-masks and film rows take N). The film rows read the shipped
# film_cpu checkpoint (experiments/film.sh trains it). SEED=S sets the exploration seed of
# every agent row (`--seed S`, folders tagged -sS): Table 2's seeds. PDIR=DIR VARIANT=NAME
# read another perception checkpoint (`--perception-dir DIR`, folders tagged -NAME): the
# ablations' variants, for the escape and gt-masks rows. escape_sq / escape_sq_dev are the
# paper's w/ SQ (`--masks static`); experiments/ablations.sh runs Table 2 from these steps.
# SHARDS=N runs each row as N processes side by side (`--shard i/N`, one XLA thread each) and
# merges them. Every row runs at --batch 1: on the quiet 2-core machine, 64 oracle valid_seen
# episodes took 147 s at B=1, 252 s at B=16, 127 s as two B=1 shards and 290 s as two B=16
# shards; 32 escape episodes 129 s at B=8 and 113 s as two B=1 shards (2026-12-20).
# A whole-split row of a learned agent takes longer than a session: `bash experiments/agent.sh
# park` copies every unfinished row folder (no summary.json yet) to docs/runs/inflight/ to be
# committed, and a later run of the same row (with the same SHARDS) starts from that copy when
# runs/ has none; the copy is removed once the row is complete.
set -u
cd "$(dirname "$0")/.."
root=runs/evaluate
parked=docs/runs/inflight
mkdir -p "$root"
shards=${SHARDS:-1}
seed=${SEED:-0}
run() {   # name, then escape evaluate's arguments (every row: --batch 1 --resume)
    local name=$1; shift
    set -- "$@" --batch 1 --resume
    if [ "$seed" != 0 ]; then set -- "$@" --seed "$seed"; name=$name-s$seed; fi
    local out=$root/$name
    if [ ! -d "$out" ] && [ -d "$parked/$name" ]; then
        cp -r "$parked/$name" "$out" && echo "== $name: resuming the lines parked in $parked/$name"
    fi
    echo "== $name: escape evaluate $* --out $out ($(date -u +%FT%TZ))"
    if [ "$shards" = 1 ]; then
        /usr/bin/time -f "%e s wall" escape evaluate "$@" --out "$out" --json \
            > "$root/$name.metrics.jsonl" && rm -rf "${parked:?}/$name" || echo "!! $name failed"
        return
    fi
    local pids=() i
    for ((i = 0; i < shards; i++)); do
        XLA_FLAGS="--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1" \
            escape evaluate "$@" --out "$out" --shard "$i/$shards" 2> "$out.shard-$i.log" &
        pids+=($!)
    done
    local ok=1 p
    for p in "${pids[@]}"; do wait "$p" || ok=0; done
    if [ $ok = 1 ]; then
        escape evaluate merge "$out" --json > "$root/$name.metrics.jsonl" &&
            rm -rf "${parked:?}/$name" || echo "!! $name merge failed"
    else
        echo "!! $name: a shard failed"
    fi
}
n=${SUBSET:-0}; sub=(); tag=""; [ "$n" != 0 ] && { sub=(--episodes "$n"); tag="-n$n"; }
m=${ESCAPE_EPISODES:-0}; few=(); etag=""; [ "$m" != 0 ] && { few=(--episodes "$m"); etag="-n$m"; }
pdir=(); vtag=""
if [ -n "${PDIR:-}" ]; then
    pdir=(--perception-dir "$PDIR"); vtag="-${VARIANT:?VARIANT must name the PDIR rows}"
fi
steps=${*:-"expert expert_dev oracle oracle_sub noaep dev goal goal_dev gt escape gt_dev escape_dev film film_dev noaep_dev noaep_goal noaep_goal_dev gt_goal gt_goal_dev escape_goal escape_goal_dev escape_noaep escape_noaep_dev escape_sq escape_sq_dev"}
for s in $steps; do
    case $s in
    park)       for d in "$root"/*/; do
                    d=${d%/}
                    [ -f "$d/config.json" ] && [ ! -f "$d/summary.json" ] || continue
                    mkdir -p "$parked" && rm -rf "$parked/${d##*/}" && cp -r "$d" "$parked/" &&
                        echo "parked $d -> $parked/${d##*/} ($(cat "$d"/episodes*.jsonl | wc -l) episodes)"
                done ;;
    expert)     escape evaluate --split valid_seen --expert --json > "$root/expert-valid_seen.metrics.jsonl" ;;
    expert_dev) escape evaluate --split dev_unseen --expert --json > "$root/expert-dev_unseen.metrics.jsonl" ;;
    oracle)     run oracle-valid_seen --split valid_seen --perception oracle ;;
    oracle_sub) [ "$n" != 0 ] && run oracle-sub-valid_seen$tag --split valid_seen --perception oracle "${sub[@]}" \
                    --reuse "$root/oracle-valid_seen" ;;
    noaep)      run oracle-noaep-valid_seen$tag --split valid_seen --perception oracle --no-aep "${sub[@]}" ;;
    dev)        run oracle-dev_unseen$tag --split dev_unseen --perception oracle "${sub[@]}" ;;
    goal)       run oracle-goal-valid_seen$tag --split valid_seen --perception oracle --instructions goal "${sub[@]}" ;;
    goal_dev)   run oracle-goal-dev_unseen$tag --split dev_unseen --perception oracle --instructions goal "${sub[@]}" ;;
    gt)         run gt-masks-valid_seen$vtag$etag --split valid_seen --perception gt-masks "${pdir[@]}" "${few[@]}" ;;
    escape)     run escape-valid_seen$vtag$etag --split valid_seen --perception escape "${pdir[@]}" "${few[@]}" ;;
    gt_dev)     run gt-masks-dev_unseen$vtag$etag --split dev_unseen --perception gt-masks "${pdir[@]}" "${few[@]}" ;;
    escape_dev) run escape-dev_unseen$vtag$etag --split dev_unseen --perception escape "${pdir[@]}" "${few[@]}" ;;
    film)       run film-valid_seen$etag --split valid_seen --perception film "${few[@]}" ;;
    film_dev)   run film-dev_unseen$etag --split dev_unseen --perception film "${few[@]}" ;;
    noaep_dev)  run oracle-noaep-dev_unseen$tag --split dev_unseen --perception oracle --no-aep "${sub[@]}" ;;
    noaep_goal) run oracle-noaep-goal-valid_seen$tag --split valid_seen --perception oracle --no-aep \
                    --instructions goal "${sub[@]}" ;;
    noaep_goal_dev) run oracle-noaep-goal-dev_unseen$tag --split dev_unseen --perception oracle --no-aep \
                    --instructions goal "${sub[@]}" ;;
    gt_goal)    run gt-masks-goal-valid_seen$etag --split valid_seen --perception gt-masks --instructions goal "${few[@]}" ;;
    gt_goal_dev) run gt-masks-goal-dev_unseen$etag --split dev_unseen --perception gt-masks --instructions goal "${few[@]}" ;;
    escape_goal) run escape-goal-valid_seen$etag --split valid_seen --perception escape --instructions goal "${few[@]}" ;;
    escape_goal_dev) run escape-goal-dev_unseen$etag --split dev_unseen --perception escape --instructions goal "${few[@]}" ;;
    escape_sq)  run escape-sq-valid_seen$vtag$etag --split valid_seen --perception escape --masks static \
                    "${pdir[@]}" "${few[@]}" ;;
    escape_sq_dev) run escape-sq-dev_unseen$vtag$etag --split dev_unseen --perception escape \
                    --masks static "${pdir[@]}" "${few[@]}" ;;
    escape_noaep) run escape-noaep-valid_seen$vtag$etag --split valid_seen --perception escape --no-aep \
                    "${pdir[@]}" "${few[@]}" ;;
    escape_noaep_dev) run escape-noaep-dev_unseen$vtag$etag --split dev_unseen --perception escape \
                    --no-aep "${pdir[@]}" "${few[@]}" ;;
    *) echo "unknown step $s" ;;
    esac
done

#!/usr/bin/env bash
# Score an exported perception folder as every shipped one is scored (issue 22): map and image
# mIoU, depth, per-group figures on the first 40 trajectories x 32 frames of dev_unseen and
# valid_seen, with real and with black frames; the lines go to DIR/<split>-<control>.jsonl.
# With SHIP=1 the folder is then copied to the package's perception_cpu (what `--perception
# escape` reads by default). Re-running skips the files already written.
# Usage: bash experiments/score_perception.sh DIR
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${1:?usage: score_perception.sh DIR}
for split in dev_unseen valid_seen; do
  every=$([ $split = dev_unseen ] && echo 4 || echo 6)
  [ -f runs/data/$split/index.jsonl ] || \
    escape alfred collect --split $split --every $every --limit 40 --out runs/data/$split
  for control in none black; do
    [ -s "$OUT/$split-$control.jsonl" ] || \
      escape eval perception --data runs/data/$split --split $split --perception-dir "$OUT" \
        --monitor none --control $control --json > "$OUT/$split-$control.jsonl"
  done
done
if [ "${SHIP:-0}" = 1 ]; then
  rm -rf escape_jax/data/checkpoints/perception_cpu
  cp -r "$OUT" escape_jax/data/checkpoints/perception_cpu
  rm -f escape_jax/data/checkpoints/perception_cpu/*.jsonl
fi

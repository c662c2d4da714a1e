#!/usr/bin/env bash
# The lifted-evidence memory (issue 22, MappingConfig.lift): from the shipped cpu checkpoint,
# stage A pretrains the depth head (and keeps training the backbone, pixel head and class
# vectors) on single frames; stage B trains the joint objective with the lifted evidence in
# the map, the grid's origin moved by up to 12 whole cells and the world turned by quarter
# turns (so a cell's index says nothing about its content). Then dev_unseen is scored with
# real and black frames. Re-running skips finished stages and resumes a stopped one.
set -euo pipefail
cd "$(dirname "$0")/.."
DATA=runs/data/train_e32
[ -f $DATA/index.jsonl ] || escape alfred collect --split train --every 32 --out $DATA
[ -f runs/data/dev_unseen/index.jsonl ] || \
  escape alfred collect --split dev_unseen --every 4 --limit 40 --out runs/data/dev_unseen
MAP=(--map-set depth_bins=16 --map-set depth_max=8 --map-set lift=true)
stage() {  # stage WORKDIR INIT EXPORT SETTINGS...
  local dir=$1 init=$2 out=$3; shift 3
  if [ ! -f "$out/meta.json" ]; then
    RESUME=$([ -d "$dir/checkpoints" ] && echo --resume || true)
    escape train perception --preset cpu --data $DATA --workdir "$dir" $RESUME \
      --set init="$init" "${MAP[@]}" "$@"
    python -m escape_jax.train.export "$dir" --out "$out"
  fi
}
stage runs/lift_a escape_jax/data/checkpoints/perception_cpu runs/lift_stage_a \
  --set objective=image --set batch=16 --set img_pos_weight=2 --set dice_img=1 \
  --set steps=${STEPS_A:-600} --set warmup=20 --set lr=5e-4 --set checkpoint_every=50 --set log_every=10
stage runs/lift_b runs/lift_stage_a runs/lift_stage_b \
  --set batch=2 --set window=8 --set pos_weight=10 --set img_pos_weight=2 --set dice_map=1 \
  --set dice_img=1 --set shift_cells=12 --set rotate=true --set steps=${STEPS_B:-60} \
  --set warmup=5 --set lr=3e-4 --set checkpoint_every=10 --set log_every=5 \
  ${STOP_B:+--stop-after $STOP_B}      # the 2026-12-18 run: STOP_B=40
for ck in runs/lift_stage_a runs/lift_stage_b; do
  for control in none black; do
    escape eval perception --data runs/data/dev_unseen --perception-dir $ck --monitor none \
      --control $control --json > $ck/dev_unseen-$control.jsonl
  done
done

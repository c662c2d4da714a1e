#!/usr/bin/env bash
# Stages 2 to 9 of the shipped cpu run, each fine-tuning the previous one's export; resume
# with the same command after an interruption. Stage 2: the cpu preset's soft pooling and class
# vectors, from stage 1 (experiments/perception_cpu.sh, hard pooling, 480 steps). Stage 3: adds
# soft-Dice terms to both losses. Stage 4: more of stage 3 at a lower rate. Stage 5: image
# pretraining (objective=image: single frames, 16 a step, backbone + pixel head + class vectors
# only). Stage 6: the joint objective of stage 4 again from stage 5. Stage 7: stage 6's settings
# again with OME's samples kept near their anchors (ome_ring=0.25) and one anchor height per
# head (ome_anchor_prior=3). Stage 8: more of stage 7 with another seed (new windows); stage 9:
# more of stage 8 with seed 9. Then the monitor learns on stage 9's maps, and evaluation.
set -euo pipefail
stage() {  # stage WORKDIR INIT EXPORT SETTINGS...
  local dir=$1 init=$2 out=$3; shift 3
  if [ ! -f "$out/meta.json" ]; then
    RESUME=$([ -d "$dir/checkpoints" ] && echo --resume || true)
    escape train perception --preset cpu --data runs/data/train --workdir "$dir" $RESUME \
      --set init="$init" --set batch=2 --set window=8 --set pos_weight=10 --set img_pos_weight=2 \
      --set log_every=5 "$@"
    python -m escape_jax.train.export "$dir" --out "$out"
  fi
}
stage runs/perception_cpu2 runs/perception_cpu_stage1 runs/perception_cpu_stage2 \
  --set steps=150 --set warmup=10 --set lr=6e-4 --set checkpoint_every=20
stage runs/perception_cpu3 runs/perception_cpu_stage2 runs/perception_cpu_stage3 \
  --set steps=90 --set warmup=5 --set lr=4e-4 --set dice_map=1 --set dice_img=1 --set checkpoint_every=10
# Stage 4 (2026-12-15): 80 steps of a 150-step schedule at lr 3e-4 (the run was stopped there).
stage runs/perception_cpu4 runs/perception_cpu_stage3 runs/perception_cpu_stage4 \
  --set steps=150 --set warmup=5 --set lr=3e-4 --set dice_map=1 --set dice_img=1 \
  --set checkpoint_every=10 --stop-after 80
# Stage 5 (2026-12-15): 1,500 steps of 16 single frames (24,000 frames, ~25 minutes).
if [ ! -f runs/perception_cpu_stage5/meta.json ]; then
  RESUME=$([ -d runs/perception_cpu5/checkpoints ] && echo --resume || true)
  escape train perception --preset cpu --data runs/data/train --workdir runs/perception_cpu5 $RESUME \
    --set objective=image --set init=runs/perception_cpu_stage4 --set batch=16 \
    --set img_pos_weight=2 --set dice_img=1 --set steps=1500 --set warmup=50 --set lr=5e-4 \
    --set checkpoint_every=100 --set log_every=10
  python -m escape_jax.train.export runs/perception_cpu5 --out runs/perception_cpu_stage5
fi
stage runs/perception_cpu6 runs/perception_cpu_stage5 runs/perception_cpu_stage6 \
  --set steps=200 --set warmup=5 --set lr=3e-4 --set dice_map=1 --set dice_img=1 \
  --set checkpoint_every=10
# Stage 7 (2026-12-15): 200 steps, ~45 minutes.
stage runs/perception_cpu7 runs/perception_cpu_stage6 runs/perception_cpu_stage7 \
  --map-set ome_ring=0.25 --map-set ome_anchor_prior=3 \
  --set steps=200 --set warmup=5 --set lr=3e-4 --set dice_map=1 --set dice_img=1 \
  --set checkpoint_every=10
# Stage 8 (2026-12-15): 200 steps, ~33 minutes; seed 8, as stages 4, 6 and 7 drew the same
# windows with seed 0.
stage runs/perception_cpu8 runs/perception_cpu_stage7 runs/perception_cpu_stage8 \
  --map-set ome_ring=0.25 --map-set ome_anchor_prior=3 \
  --set steps=200 --set warmup=5 --set lr=3e-4 --set dice_map=1 --set dice_img=1 \
  --set checkpoint_every=10 --set seed=8
# Stage 9 (2026-12-15): 200 steps, ~75 minutes with two other runs beside it; seed 9.
stage runs/perception_cpu9 runs/perception_cpu_stage8 runs/perception_cpu_stage9 \
  --map-set ome_ring=0.25 --map-set ome_anchor_prior=3 \
  --set steps=200 --set warmup=5 --set lr=3e-4 --set dice_map=1 --set dice_img=1 \
  --set checkpoint_every=10 --set seed=9
python -m escape_jax.train.export runs/perception_cpu9      # -> the shipped perception_cpu
# The shipped monitor (2026-12-15): the cpu preset (1,500 steps, pos_weight 3) on the
# manipulable-in-range labels, over stage 9's predicted maps. runs/data must hold datasets
# collected with those labels (older ones are refused: re-collect them with the lines of
# experiments/perception_cpu.sh after moving the old folders away).
RESUME=$([ -d runs/monitor_cpu9m2/checkpoints ] && echo --resume || true)
escape train monitor --preset cpu --data runs/data/train --workdir runs/monitor_cpu9m2 $RESUME \
  --perception runs/perception_cpu_stage9 --set log_every=5
python -m escape_jax.train.export runs/monitor_cpu9m2
escape eval perception --data runs/data/valid_seen --split valid_seen --json
escape eval perception --data runs/data/dev_unseen --split dev_unseen --json
# Stage 10 (2026-12-15, measured, not shipped: map mIoU +0.00004 / +0.00007, image +0.0035 /
# +0.002, monitor F1 lower on the old monitor labels; docs/training.md): 200 steps from stage 9, seed 10, ~60 minutes
# with a parser training beside it. Run with STAGE10=1.
if [ "${STAGE10:-0}" = 1 ]; then
  stage runs/perception_cpu10 runs/perception_cpu_stage9 runs/perception_cpu_stage10 \
    --map-set ome_ring=0.25 --map-set ome_anchor_prior=3 \
    --set steps=200 --set warmup=5 --set lr=3e-4 --set dice_map=1 --set dice_img=1 \
    --set checkpoint_every=10 --set seed=10
  RESUME=$([ -d runs/monitor_cpu10/checkpoints ] && echo --resume || true)
  escape train monitor --preset cpu --data runs/data/train --workdir runs/monitor_cpu10 $RESUME \
    --perception runs/perception_cpu_stage10 \
    --set steps=600 --set checkpoint_every=50 --set log_every=5
  python -m escape_jax.train.export runs/monitor_cpu10 --out runs/monitor_cpu_stage10
  for s in valid_seen dev_unseen; do
    escape eval perception --data runs/data/$s --split $s --json \
      --perception-dir runs/perception_cpu_stage10 --monitor runs/monitor_cpu_stage10
  done
fi

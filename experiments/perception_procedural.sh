#!/usr/bin/env bash
# Do procedural houses help as extra training data? An A/B of one fine-tuning stage: stage 9 of
# experiments/perception_cpu_finetune.sh (from stage 8, seed 9, ALFRED's 399 train
# trajectories) against the same stage on those plus 100 procedural episodes solved by the
# expert planner (4,135 frames more, 20%). Both are evaluated on the same 40 + 40 trajectories.
set -euo pipefail
if [ ! -f runs/data/train_proc/index.jsonl ]; then
  cp -r runs/data/train runs/data/train_proc.tmp      # the ALFRED records, then 100 procedural
  escape alfred collect --limit 0 --procedural 100 --out runs/data/train_proc.tmp
  mv runs/data/train_proc.tmp runs/data/train_proc
fi
if [ ! -f runs/perception_cpu_stage9p/meta.json ]; then
  RESUME=$([ -d runs/perception_cpu9p/checkpoints ] && echo --resume || true)
  escape train perception --preset cpu --data runs/data/train_proc --workdir runs/perception_cpu9p \
    $RESUME --set init=runs/perception_cpu_stage8 --map-set ome_ring=0.25 \
    --map-set ome_anchor_prior=3 --set batch=2 --set window=8 --set pos_weight=10 \
    --set img_pos_weight=2 --set log_every=5 --set steps=200 --set warmup=5 --set lr=3e-4 \
    --set dice_map=1 --set dice_img=1 --set checkpoint_every=10 --set seed=9
  python -m escape_jax.train.export runs/perception_cpu9p --out runs/perception_cpu_stage9p
fi
for s in dev_unseen valid_seen; do
  for p in runs/perception_cpu_stage9 runs/perception_cpu_stage9p; do
    escape eval perception --data runs/data/$s --split $s --json --perception-dir $p --monitor none
  done
done

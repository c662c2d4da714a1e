#!/usr/bin/env bash
# Stage 1 of the shipped cpu run: collect replayed expert frames and train the cpu preset with
# the paper's hard pooling and no class vectors (resume with the same command after an
# interruption); export it to runs/perception_cpu_stage1 for stage 2
# (experiments/perception_cpu_finetune.sh), which fine-tunes it into the shipped checkpoint.
set -euo pipefail
[ -f runs/data/train/index.jsonl ]      || escape alfred collect --split train --every 16 --limit 400 --out runs/data/train
[ -f runs/data/valid_seen/index.jsonl ] || escape alfred collect --split valid_seen --every 6 --limit 40 --out runs/data/valid_seen
[ -f runs/data/dev_unseen/index.jsonl ] || escape alfred collect --split dev_unseen --every 4 --limit 40 --out runs/data/dev_unseen
RESUME=$([ -d runs/perception_cpu/checkpoints ] && echo --resume || true)
escape train perception --preset cpu --data runs/data/train --workdir runs/perception_cpu $RESUME \
  --set batch=2 --set window=8 --set steps=480 --set warmup=30 --set lr=6e-4 \
  --set pos_weight=10 --set img_pos_weight=2 --set checkpoint_every=20 --set log_every=5 \
  --map-set pooling=hard --map-set class_embed=false
python -m escape_jax.train.export runs/perception_cpu --out runs/perception_cpu_stage1

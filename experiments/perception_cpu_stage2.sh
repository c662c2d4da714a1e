#!/usr/bin/env bash
# Stage 2 of the shipped cpu run: start from stage 1 (experiments/perception_cpu.sh, hard
# pooling, 480 steps) and fine-tune with the cpu preset's soft pooling; resume with the same
# command after an interruption. Then retrain the monitor on the new maps and evaluate.
set -euo pipefail
STAGE1=${STAGE1:-runs/perception_cpu_stage1}   # the export of stage 1 (python -m escape_jax.train.export runs/perception_cpu)
RESUME=$([ -d runs/perception_cpu2/checkpoints ] && echo --resume || true)
escape train perception --preset cpu --data runs/data/train --workdir runs/perception_cpu2 $RESUME \
  --set init=$STAGE1 --set batch=2 --set window=8 --set steps=150 --set warmup=10 --set lr=6e-4 \
  --set pos_weight=10 --set img_pos_weight=2 --set checkpoint_every=20 --set log_every=5
python -m escape_jax.train.export runs/perception_cpu2
RESUME=$([ -d runs/monitor_cpu2/checkpoints ] && echo --resume || true)
escape train monitor --preset cpu --data runs/data/train --workdir runs/monitor_cpu2 $RESUME \
  --set steps=600 --set checkpoint_every=50 --set log_every=5
python -m escape_jax.train.export runs/monitor_cpu2
escape eval perception --data runs/data/valid_seen --split valid_seen --json
escape eval perception --data runs/data/dev_unseen --split dev_unseen --json

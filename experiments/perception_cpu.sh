#!/usr/bin/env bash
# Collect replayed expert frames, train the cpu preset (resume with the same command after an
# interruption), export the parameters the package ships, and evaluate them.
set -euo pipefail
[ -f runs/data/train/index.jsonl ]      || escape alfred collect --split train --every 16 --limit 400 --out runs/data/train
[ -f runs/data/valid_seen/index.jsonl ] || escape alfred collect --split valid_seen --every 6 --limit 40 --out runs/data/valid_seen
[ -f runs/data/dev_unseen/index.jsonl ] || escape alfred collect --split dev_unseen --every 4 --limit 40 --out runs/data/dev_unseen
RESUME=$([ -d runs/perception_cpu/checkpoints ] && echo --resume || true)
escape train perception --preset cpu --data runs/data/train --workdir runs/perception_cpu $RESUME \
  --set batch=2 --set window=8 --set steps=480 --set warmup=30 --set lr=6e-4 \
  --set pos_weight=10 --set img_pos_weight=2 --set checkpoint_every=20 --set log_every=5
python -m escape_jax.train.export runs/perception_cpu     # the monitor learns on its maps
RESUME=$([ -d runs/monitor_cpu/checkpoints ] && echo --resume || true)
escape train monitor --preset cpu --data runs/data/train --workdir runs/monitor_cpu $RESUME \
  --set steps=600 --set checkpoint_every=50 --set log_every=5
python -m escape_jax.train.export runs/monitor_cpu
escape eval perception --data runs/data/valid_seen --split valid_seen --json
escape eval perception --data runs/data/dev_unseen --split dev_unseen --json

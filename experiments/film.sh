#!/usr/bin/env bash
# The FILM-style depth-projection baseline (issue 23, `--perception film`): the shipped cpu
# checkpoint's backbone, 2D pixel head and class vectors trained on, with a depth head
# (`escape train film`: the image objective on single frames, depth from the renderer as
# supervision, none at run time), exported to runs/film_cpu/export; then its map, masks and
# depth scored on dev_unseen with real and black frames, beside the same checkpoint read as
# ESCAPE's memory. SHIP=1 copies the export to the package's film_cpu (what `--perception film`
# reads by default). Re-running skips the finished training and resumes a stopped one.
set -euo pipefail
cd "$(dirname "$0")/.."
DATA=runs/data/train_e32
RUN=${RUN:-runs/film_cpu}
[ -f $DATA/index.jsonl ] || escape alfred collect --split train --every 32 --out $DATA
[ -f runs/data/dev_unseen/index.jsonl ] || \
  escape alfred collect --split dev_unseen --every 4 --limit 40 --out runs/data/dev_unseen
if [ ! -f $RUN/export/meta.json ]; then
  RESUME=$([ -d $RUN/checkpoints ] && echo --resume || true)
  escape train film --preset cpu --data $DATA --workdir $RUN $RESUME \
    --set init=escape_jax/data/checkpoints/perception_cpu --set batch=16 \
    --set img_pos_weight=2 --set dice_img=1 --set steps=${STEPS:-600} --set warmup=20 \
    --set lr=5e-4 --set checkpoint_every=50 --set log_every=10
fi
for control in none black; do
  escape eval perception --data runs/data/dev_unseen --split dev_unseen --perception film \
    --perception-dir $RUN/export --control $control --json > $RUN/dev_unseen-film-$control.jsonl
done
escape eval perception --data runs/data/dev_unseen --split dev_unseen \
  --perception-dir $RUN/export --monitor none --json > $RUN/dev_unseen-escape.jsonl
if [ "${SHIP:-0}" = 1 ]; then
  rm -rf escape_jax/data/checkpoints/film_cpu
  cp -r $RUN/export escape_jax/data/checkpoints/film_cpu
fi

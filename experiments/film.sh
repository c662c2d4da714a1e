#!/usr/bin/env bash
# The FILM-style depth-projection baseline (issue 23, `--perception film`): the cpu
# checkpoint's backbone, 2D pixel head and class vectors trained on, with a depth head
# (`escape train film`: the image objective on single frames, depth from the renderer as
# supervision, none at run time), exported to runs/film_cpu/export; then its map, masks and
# depth scored on dev_unseen with real and black frames, beside the same checkpoint read as
# ESCAPE's memory. SHIP=1 copies the export to the package's film_cpu (what `--perception film`
# reads by default). Re-running skips the finished training and resumes a stopped one.
# The shipped film_cpu started from the stage-9 perception_cpu that the package shipped until
# 2026-12-22 (commit 7524339; since then perception_cpu is the lifted-evidence memory that
# experiments/perception_lift.sh trains from film_cpu): it is taken from git unless INIT is set.
set -euo pipefail
cd "$(dirname "$0")/.."
DATA=runs/data/train_e32
RUN=${RUN:-runs/film_cpu}
[ -f $DATA/index.jsonl ] || escape alfred collect --split train --every 32 --out $DATA
[ -f runs/data/dev_unseen/index.jsonl ] || \
  escape alfred collect --split dev_unseen --every 4 --limit 40 --out runs/data/dev_unseen
INIT=${INIT:-runs/perception_cpu_stage9}
if [ ! -f $INIT/meta.json ]; then
  mkdir -p $INIT
  git archive 7524339 escape_jax/data/checkpoints/perception_cpu | tar -x --strip-components=4 -C $INIT
fi
if [ ! -f $RUN/export/meta.json ]; then
  RESUME=$([ -d $RUN/checkpoints ] && echo --resume || true)
  escape train film --preset cpu --data $DATA --workdir $RUN $RESUME \
    --set init=$INIT --set batch=16 \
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

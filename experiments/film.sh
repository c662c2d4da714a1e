#!/usr/bin/env bash
# The FILM-style depth-projection baseline (issue 23, `--perception film`): the cpu
# checkpoint's backbone, 2D pixel head and class vectors trained on, with a depth head
# (`escape train film`: the image objective on single frames, depth from the renderer as
# supervision, none at run time), in two stages:
#  1. 600 steps from the stage-9 perception_cpu that the package shipped until 2026-12-22
#     (commit 7524339, taken from git unless INIT is set) -> runs/film_cpu/export (shipped as
#     film_cpu until 2026-12-22, second session of the day);
#  2. 1200 steps more from that export with the 2D features at stride 4 (`fine_masks`,
#     issue 22 item 4) -> runs/film_cpu_s4/export (shipped as film_cpu s4 until 2026-12-22,
#     fifth session);
#  3. 2400 steps more from that export on four times the trajectories (every 8th training
#     trajectory, runs/data/train_e8) -> runs/film_cpu_e8/export (shipped since).
# Then its map, masks and depth are scored on dev_unseen with real and black frames.
#  4. the stage-3 export with a class kept in a cell only where it holds a third of the frames
#     that lifted anything there (`film_share=0.34`, no parameter changes; benchmarks/
#     map_votes.py) -> runs/film_cpu_e8/share, scored on dev_unseen and valid_seen (shipped
#     since 2026-12-24 as film_cpu e8 share).
# SHIP=1 copies the stage-4 folder to the package's film_cpu (what `--perception film` reads by
# default; experiments/perception_lift.sh starts ESCAPE's memory from it). Re-running skips
# finished stages and resumes a stopped one.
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
stage() {   # workdir, data, then the stage's own escape train film arguments (once; resumes)
  local run=$1 data=$2; shift 2
  [ -f $run/export/meta.json ] && return
  local resume=$([ -d $run/checkpoints ] && echo --resume || true)
  escape train film --preset cpu --data $data --workdir $run $resume --set batch=16 \
    --set img_pos_weight=2 --set dice_img=1 --set warmup=20 --set lr=5e-4 "$@"
}
stage $RUN $DATA --set init=$INIT --set steps=${STEPS:-600} \
  --set checkpoint_every=50 --set log_every=10
RUN2=${RUN2:-runs/film_cpu_s4}
stage $RUN2 $DATA --map-set fine_masks=true --set init=$RUN/export --set steps=${STEPS2:-1200} \
  --set checkpoint_every=100 --set log_every=20
DATA3=runs/data/train_e8
RUN3=${RUN3:-runs/film_cpu_e8}
[ -f $DATA3/index.jsonl ] || escape alfred collect --split train --every 8 --out $DATA3
stage $RUN3 $DATA3 --map-set fine_masks=true --set init=$RUN2/export --set steps=${STEPS3:-2400} \
  --set checkpoint_every=100 --set log_every=20
for run in $RUN2 $RUN3; do
  for control in none black; do
    [ -s $run/dev_unseen-film-$control.jsonl ] || \
      escape eval perception --data runs/data/dev_unseen --split dev_unseen --perception film \
        --perception-dir $run/export --control $control --json > $run/dev_unseen-film-$control.jsonl
  done
done
SHARE=$RUN3/share   # the name is the label run summaries and tables give the checkpoint
[ -f $SHARE/meta.json ] || python -m escape_jax.train.export --switch $RUN3/export --out $SHARE \
  --map-set film_share=0.34 --name "film_cpu e8 share"
for split in dev_unseen valid_seen; do
  for control in none black; do
    [ -s $SHARE/$split-film-$control.jsonl ] || \
      escape eval perception --data runs/data/$split --split $split --perception film \
        --perception-dir $SHARE --control $control --json > $SHARE/$split-film-$control.jsonl
  done
done
if [ "${SHIP:-0}" = 1 ]; then
  rm -rf escape_jax/data/checkpoints/film_cpu
  cp -r $SHARE escape_jax/data/checkpoints/film_cpu
  rm -f escape_jax/data/checkpoints/film_cpu/*.jsonl
fi

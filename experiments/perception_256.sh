#!/usr/bin/env bash
# The 2D side at a 256 px input (docs/training.md, "The blind classes are learned out"): the
# shipped model reads the frame at 128 px, where Spoon, Fork, Knife... are never seen
# (benchmarks/small_objects.py). From the shipped film_cpu (film_cpu e8 share, FILM),
#  1. the same parameters switched to image_size=256 -> runs/film_cpu_e8_at256;
#  2. STEPS (600) image-objective steps at 256 px on runs/data/train (film.sh's recipe, batch
#     16, lr 5e-4) -> RUN/export (RUN: runs/film_256);
#  3. the shipped perception_cpu (SRC, splat e8) switched to image_size=256 (and lift_splat=SPLAT,
#     default 32) with that 2D side (--image-side) -> OUT (runs/splat_256), no joint training;
#  4. both 2D sides through benchmarks/small_objects.py at their own input size, and OUT through
#     score_perception.sh (maps, masks; dev_unseen and valid_seen; real and black frames).
# ~35 minutes of training and ~10 of scoring on the quiet machine.
# Re-running skips what is done and resumes a stopped stage 2.
set -euo pipefail
cd "$(dirname "$0")/.."
FILM=${FILM:-escape_jax/data/checkpoints/film_cpu}
SRC=${SRC:-escape_jax/data/checkpoints/perception_cpu}
AT=runs/film_cpu_e8_at256
RUN=${RUN:-runs/film_256}
OUT=${OUT:-runs/splat_256}
DATA=runs/data/train
[ -f $DATA/index.jsonl ] || escape alfred collect --split train --every 16 --limit 400 --out $DATA
[ -f $AT/meta.json ] || python -m escape_jax.train.export --switch $FILM --out $AT \
  --map-set image_size=256 --name "film_cpu e8 at 256"
if [ ! -f $RUN/export/meta.json ]; then
  resume=$([ -d $RUN/checkpoints ] && echo --resume || true)
  escape train film --preset cpu --data $DATA --workdir $RUN $resume --set batch=16 \
    --set img_pos_weight=2 --set dice_img=1 --set warmup=20 --set lr=5e-4 \
    --map-set fine_masks=true --map-set image_size=256 --map-set film_share=0.34 \
    --set init=$AT --set steps=${STEPS:-600} --set checkpoint_every=50 --set log_every=10
fi
[ -f $OUT/meta.json ] || python -m escape_jax.train.export --switch $SRC --image-side $RUN/export \
  --out $OUT --map-set image_size=256 --map-set lift_splat=${SPLAT:-32} \
  --name "${NAME:-perception_cpu splat 256}"
mkdir -p docs/runs/benchmarks
for dir in $SRC $OUT; do
  tag=$(basename $dir)
  [ -s $OUT/small_objects.$tag.jsonl ] || python benchmarks/small_objects.py --perception-dir $dir \
    --json > $OUT/small_objects.$tag.jsonl
done
bash experiments/score_perception.sh $OUT

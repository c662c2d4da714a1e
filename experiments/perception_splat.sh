#!/usr/bin/env bash
# ESCAPE's memory reading the frame FILM's way (issue 22; docs/training.md, "A class must hold
# its share"): no training. From the lift memory of experiments/perception_lift.sh (SRC,
# default runs/lift2_cal: perception_cpu lift s4) and the 2D side of experiments/film.sh's
# stage 3 (DONOR, default runs/film_cpu_e8/export: film_cpu e8, the backbone, pixel and depth
# heads and class vectors trained 2,400 steps longer on four times the trajectories), one
# export (python -m escape_jax.train.export --switch SRC --image-side DONOR) that
#  * puts the frame's pixels in cells (lift_splat=32, the stride-4 masks' own size),
#  * lets a pixel evidence only its likeliest class (lift_winner),
#  * reads each class's evidence times its share of the cell's (lift_share),
# then scores dev_unseen and valid_seen with real and black frames. SHIP=1 copies it to the
# package's perception_cpu. Re-running skips what is done.
set -euo pipefail
cd "$(dirname "$0")/.."
SRC=${SRC:-runs/lift2_cal}
DONOR=${DONOR:-runs/film_cpu_e8/export}
OUT=${OUT:-runs/lift_e8_splat}
for need in "$SRC" "$DONOR"; do
  [ -f "$need/meta.json" ] || { echo "$need: missing (experiments/perception_lift.sh and experiments/film.sh make it)"; exit 1; }
done
[ -f "$OUT/meta.json" ] || python -m escape_jax.train.export --switch "$SRC" --image-side "$DONOR" \
  --out "$OUT" --map-set lift_splat=32 --map-set lift_winner=true --map-set lift_share=true \
  --name "${NAME:-perception_cpu splat e8}"
bash experiments/score_perception.sh "$OUT"    # SHIP=1 passes through

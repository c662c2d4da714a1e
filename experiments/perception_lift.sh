#!/usr/bin/env bash
# ESCAPE's lift memory (issue 22, MappingConfig.lift): shipped from 2026-12-22 as perception_cpu
# lift s4, and since 2026-12-24 the source of the shipped perception_cpu, which reads the frame
# through film.sh's stage-3 2D side (experiments/perception_splat.sh). Its 2D side
# (backbone, pixel head at stride 4, class vectors, depth head) is the FILM-style baseline's
# image stages (bash experiments/film.sh: stages 1-2, runs/film_cpu_s4; MAPSETS must match
# its switches). From it:
#  B. the joint objective with the lifted evidence in the map, the grid's origin moved by up
#     to 12 whole cells and the world turned by quarter turns (so a cell's index says nothing
#     about its content), the lift readout's gains and biases at READOUT x the learning rate;
#     OME keeps the sampling switches its parameters were trained with (ring 0.25, anchor
#     prior 3). A 150-step schedule stopped at step STOP (60: ~25 s a step on 2 cores).
#  C. the readout calibrated (python -m escape_jax.train.calibrate): per-class gains and
#     biases fitted on 40 training trajectories' lifted evidence, the BCE weight chosen on the
#     20 after them.
# Then dev_unseen and valid_seen are scored with real and black frames. SHIP=1 copies the
# result to the package's perception_cpu (as shipped until 2026-12-24; perception_splat.sh ships today's).
# Re-running skips finished stages and resumes a stopped one.
set -euo pipefail
cd "$(dirname "$0")/.."
DATA=runs/data/train_e32
# Lift s4 (shipped 2026-12-22 .. 2026-12-24) is these defaults; lift e8 (INIT=runs/film_cpu_e8/export
# RUN=runs/lift3_b OUT=runs/lift3_cal NAME="perception_cpu lift e8") scored better maps and
# masks and a worse agent (docs/training.md, "Four times the trajectories"): not shipped.
INIT=${INIT:-runs/film_cpu_s4/export}
MAPSETS=${MAPSETS:---map-set fine_masks=true}
RUN=${RUN:-runs/lift2_b}
OUT=${OUT:-runs/lift2_cal}
[ -f $DATA/index.jsonl ] || escape alfred collect --split train --every 32 --out $DATA
if [ ! -f "$RUN/export/meta.json" ]; then
  RESUME=$([ -d "$RUN/checkpoints" ] && echo --resume || true)
  escape train perception --preset cpu --data $DATA --workdir "$RUN" $RESUME \
    --set init="$INIT" --map-set depth_bins=16 --map-set depth_max=8 --map-set lift=true \
    --map-set ome_ring=0.25 --map-set ome_anchor_prior=3 $MAPSETS \
    --set batch=2 --set window=8 --set pos_weight=10 --set img_pos_weight=2 --set dice_map=1 \
    --set dice_img=1 --set shift_cells=12 --set rotate=true --set steps=${STEPS:-150} \
    --set warmup=5 --set lr=3e-4 --set readout_lr_scale=${READOUT:-200} \
    --set checkpoint_every=10 --set log_every=5 --set seed=${SEED:-0} --stop-after ${STOP:-60}
  python -m escape_jax.train.export "$RUN" --out "$RUN/export"
fi
[ -f "$OUT/meta.json" ] || python -m escape_jax.train.calibrate "$RUN/export" --data $DATA \
  --out "$OUT" --trajectories 40 --holdout 20 --name "${NAME:-perception_cpu lift s4}"
bash experiments/score_perception.sh "$OUT"    # SHIP=1 passes through

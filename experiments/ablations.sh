#!/usr/bin/env bash
# The paper's Table 2 on the embedded benchmark (issue 23): every row on the same N evenly
# spaced episodes of dev_unseen and valid_seen (step by step), for each exploration seed.
#  base     ESCAPE, w/ GT masks, w/ SQ (`--masks static`), w/o AEP: the shipped checkpoint,
#           no training (experiments/agent.sh steps escape_dev gt_dev escape_sq_dev
#           escape_noaep_dev and their valid_seen twins).
#  no_ome   ESCAPE w/o OME (`use_ome=false`) and
#  no_mru   w/o MRU (`use_mru=false`), each trained by the shipped checkpoint's own recipe and
#           budget: experiments/perception_lift.sh's stage B from film_cpu s4 with the switch
#           (the removed block's parameters left out, train/perception.REMOVED), its readout
#           calibrated, then experiments/perception_splat.sh with film_cpu e8's 2D side; scored
#           as every checkpoint is (score_perception.sh), then the agent rows escape_dev and
#           escape with PDIR / VARIANT. Without MRU the lifted evidence still accumulates over
#           the frames (its running maximum is not MRU's); the memory's features do not.
# Grid 80 / 120 have no row: over the same 25 m room their cells are 0.3125 / 0.208 m while
# the policy moves one 0.25 m cell per MoveAhead (agent/policy.py, navigation.py); they need
# the policy to plan on a grid whose cell is not its step. The model's `static_queries`
# switch is not w/ SQ here: the lift memory reads its evidence through the class vectors,
# which are the 87 static queries `--masks static` uses.
# The image stages the variants start from are the ones the shipped checkpoint was made from,
# film_cpu s4 (commit 9459b4f) and film_cpu e8 (commit da14b24), taken from git when runs/
# lacks them. Re-running resumes every stage and row.
# Usage: [N=100] [SEEDS="0 1 2"] [SHARDS=2] bash experiments/ablations.sh [base|no_ome|no_mru ...]
set -euo pipefail
cd "$(dirname "$0")/.."
from_git() {  # commit, folder: the package's film_cpu as that commit shipped it
  [ -f "$2/meta.json" ] && return
  mkdir -p "$2"
  git archive "$1" escape_jax/data/checkpoints/film_cpu | tar -x --strip-components=4 -C "$2"
}
rows() {  # agent.sh's environment, then its steps: one run per seed
  local seed
  for seed in ${SEEDS:-0 1 2}; do
    env "$@" SEED=$seed ESCAPE_EPISODES=${N:-100} SHARDS=${SHARDS:-2} bash experiments/agent.sh $STEPS
  done
}
for v in ${*:-base no_ome no_mru}; do
  case $v in
    base)   STEPS="escape_dev gt_dev escape_sq_dev escape_noaep_dev escape gt escape_sq escape_noaep"
            rows ;;
    no_ome|no_mru)
            key=$([ $v = no_ome ] && echo use_ome || echo use_mru)
            label=$([ $v = no_ome ] && echo "w/o OME" || echo "w/o MRU")
            from_git 9459b4f runs/film_cpu_s4/export
            from_git da14b24 runs/film_cpu_e8/export
            MAPSETS="--map-set fine_masks=true --map-set $key=false" RUN=runs/abl_$v/b \
              OUT=runs/abl_$v/cal NAME="perception_cpu lift s4 $label" bash experiments/perception_lift.sh
            SRC=runs/abl_$v/cal OUT=runs/abl_$v/splat NAME="perception_cpu splat e8 $label" \
              bash experiments/perception_splat.sh
            STEPS="escape_dev escape" rows PDIR=runs/abl_$v/splat VARIANT=${v/_/-} ;;
    *)      echo "unknown variant $v (base, no_ome, no_mru)"; exit 1 ;;
  esac
done

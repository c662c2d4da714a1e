"""The memory must learn its map from the frames (issue 22): on one fixed toy-kitchen window
whose grid origin moves by random whole cells at every step, a short `train()` run reaches a
Floor IoU at least 0.2 higher with the real frames than with black ones. With the old
defaults (per-cell queries, no camera geometry, no depth cue) both fit about the same;
`experiments/memory_learnability.py` measures the same on an ALFRED window.

It FAILS today, also with the lifted evidence below (2026-12-18, 60 steps: real 0.476, black
0.459; before `lift`, with OME geometry and depth evidence, 0.268 and 0.269; docs/training.md,
"Does the memory read the frames?"): black frames reach about half the Floor from the pose
alone in this small room. It takes minutes, not seconds, so it runs only when asked:
ESCAPE_LEARNABILITY=1. Make it pass, then drop the skip so that CI guards the image path."""

import dataclasses
import os

import pytest

from escape_jax.eval.perception import evaluate_perception
from escape_jax.model.config import MappingConfig
from escape_jax.records import record_trajectory, write_records
from escape_jax.sim.actions import Action
from escape_jax.sim.env import Env
from escape_jax.train.config import PerceptionTrainConfig
from escape_jax.train.perception import train
from tests.sim.helpers import CFG as SIM, kitchen_state

FRAMES, SHIFT, COPIES = 6, 2, 4
MCFG = MappingConfig.tiny(depth_bins=8, class_embed=True, lift=True)
TCFG = PerceptionTrainConfig.tiny(window=FRAMES, batch=2, steps=60, lr=3e-3, warmup=5,
                                  checkpoint_every=60, log_every=60, shift_cells=SHIFT)


@pytest.fixture(scope="module")
def window(tmp_path_factory):
    """A 6-frame look around the toy kitchen, saved COPIES times (one shift per copy)."""
    env = Env(SIM)
    st, _, _ = kitchen_state(xz=(1.0, 1.5), yaw=0, horizon=30)
    none = (Action.STOP, 0)
    steps = [(a, -1, *none) for a in (Action.ROT_R, Action.MOVE, Action.ROT_R, Action.ROT_R,
                                      Action.MOVE)]
    rec = record_trajectory(env, st, steps, {"source": "toy"}, grid=MCFG.grid_size)
    assert rec.length + 1 == FRAMES
    return write_records(tmp_path_factory.mktemp("window"), [rec] * COPIES)


def floor_iou(window, workdir, black: bool) -> float:
    tcfg = dataclasses.replace(TCFG, control="black" if black else "")
    state = train(tcfg, window, workdir, mcfg=MCFG, quiet=True)
    res = evaluate_perception(state.params, dataclasses.replace(MCFG, dense_sampling=False),
                              str(window), frames=FRAMES, limit=COPIES, quiet=True,
                              control="black+shift" if black else "shift", shift_cells=SHIFT)
    return res["floor_iou"]


@pytest.mark.skipif(os.environ.get("ESCAPE_LEARNABILITY") != "1",
                    reason="fails today (issue 22) and takes minutes: ESCAPE_LEARNABILITY=1")
def test_real_frames_fit_the_floor_clearly_better_than_black_ones(window, tmp_path):
    real = floor_iou(window, tmp_path / "real", black=False)
    black = floor_iou(window, tmp_path / "black", black=True)
    assert real >= black + 0.2, (real, black)

"""The memory must learn its map from the frames (issue 22): the same 6-frame look around from
four starts in the toy kitchen (identical start-relative poses, different layouts), with the
grid origin moved by random whole cells at every step, so that neither a cell's index nor the
pose can say where the floor is. A short `train()` run must reach a Floor IoU at least 0.2
higher with the real frames than with black ones, which can only learn the average layout.

Measured 2026-12-23 (alone, 112 s): 0.694 real against 0.453 black at 140 steps of lr 2e-2;
100 steps gave 0.650 / 0.448 (too close to the bar), 100 steps of lr 1e-2 0.606 / 0.456. On
2026-12-20, 200 steps of lr 1e-2 gave 0.718 / 0.449 (140 s; seed 1: 0.713 / 0.462), and at
lr 3e-3 60 / 150 / 300 / 500 steps 0.519 / 0.596 / 0.683 / 0.720 against about 0.46 black. With four
copies of ONE window, black frames fit about as well as real ones (0.476 / 0.459 at 60
steps): the pose alone then says where the floor is. docs/training.md, "Does the memory read
the frames?"."""

import dataclasses

import numpy as np
import pytest

from escape_jax.eval.perception import evaluate_perception
from escape_jax.model.config import MappingConfig
from escape_jax.records import record_trajectory, write_records
from escape_jax.sim.actions import Action
from escape_jax.sim.env import Env
from escape_jax.train.config import PerceptionTrainConfig
from escape_jax.train.perception import train
from tests.sim.helpers import CFG as SIM, kitchen_state

FRAMES, SHIFT = 6, 2
STARTS = [(0.25, 0.25), (2.0, 0.5), (0.5, 1.75), (1.5, 1.25)]   # metres; all start at yaw 0
MCFG = MappingConfig.tiny(depth_bins=8, class_embed=True, lift=True)
TCFG = PerceptionTrainConfig.tiny(window=FRAMES, batch=2, steps=140, lr=2e-2, warmup=5,
                                  checkpoint_every=140, log_every=140, shift_cells=SHIFT)


@pytest.fixture(scope="module")
def window(tmp_path_factory):
    """The same 6-frame look around from every start in the toy kitchen: every window has the
    same start-relative poses, so only the frames can tell which layout the agent is in."""
    env = Env(SIM)
    none = (Action.STOP, 0)
    steps = [(a, -1, *none) for a in (Action.ROT_R, Action.MOVE, Action.ROT_R, Action.ROT_R,
                                      Action.MOVE)]
    recs = []
    for xz in STARTS:
        st, _, _ = kitchen_state(xz=xz, yaw=0, horizon=30)
        rec = record_trajectory(env, st, steps, {"source": "toy"}, grid=MCFG.grid_size)
        assert rec.length + 1 == FRAMES and all(rec.success), xz
        recs.append(rec)
    rel = [r.dynamic["agent_xz"] - r.dynamic["agent_xz"][0] for r in recs]
    assert all(np.allclose(r, rel[0]) for r in rel)
    return write_records(tmp_path_factory.mktemp("window"), recs)


def floor_iou(window, workdir, black: bool) -> float:
    tcfg = dataclasses.replace(TCFG, control="black" if black else "")
    state = train(tcfg, window, workdir, mcfg=MCFG, quiet=True)
    res = evaluate_perception(state.params, dataclasses.replace(MCFG, dense_sampling=False),
                              str(window), frames=FRAMES, limit=len(STARTS), quiet=True,
                              control="black+shift" if black else "shift", shift_cells=SHIFT)
    return res["floor_iou"]


@pytest.mark.usefixtures("xla_optimised")
def test_real_frames_fit_the_floor_clearly_better_than_black_ones(window, tmp_path):
    real = floor_iou(window, tmp_path / "real", black=False)
    black = floor_iou(window, tmp_path / "black", black=True)
    assert real >= black + 0.2, (real, black)

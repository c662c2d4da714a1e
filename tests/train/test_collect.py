"""Procedural episodes as training records: the expert's solution replayed with its labels."""

import numpy as np
import pytest

from escape_jax import categories as cat
from escape_jax.config import SimConfig
from escape_jax.records import TrajectoryDataset, batched_renderer
from escape_jax.sim import actions as act
from escape_jax.sim.actions import Action
from escape_jax.train.collect import collect_procedural, main, planner_steps


def test_planner_steps_label_interactions_with_themselves_and_walking_with_none():
    types = ["", "Apple", "Fridge"]
    rows = planner_steps([("MoveAhead_25", None), ("OpenObject", "m"), (Action.PUT, "m"),
                          ("LookDown_15", None)], [-1, 2, 2, -1], types)
    fridge = cat.class_of_type("Fridge")
    assert rows == [(Action.MOVE, -1, Action.STOP, cat.OTHER_CLASS),
                    (Action.OPEN, 2, Action.OPEN, fridge), (Action.PUT, 2, Action.PUT, fridge),
                    (Action.LOOK_DOWN, -1, Action.STOP, cat.OTHER_CLASS)]


def test_collect_procedural_records_the_expert_solution_deterministically(tmp_path):
    a = collect_procedural(tmp_path / "a", 1, 32, 24, 0.25, seed0=3)
    ds = TrajectoryDataset(a)
    assert len(ds) == 1 and ds.entries[0]["source"] == "procedural"
    rec = ds[0]
    assert rec.success.all()                          # the replay re-executes the solution
    assert rec.length == ds.entries[0]["expert_length"] > 0
    inter = np.isin(rec.action, list(act.INTERACTIVE))
    assert inter.any() and (rec.target[inter] >= 0).all() and (rec.target[~inter] == -1).all()
    assert (rec.subgoal[:-1][inter, 0] == rec.action[inter]).all()
    assert (rec.subgoal[:-1][~inter, 0] == Action.STOP).all()
    assert rec.scene["obj_type"].shape[0] == 192      # ALFRED scenes' slots: one dataset holds both
    w = ds.window_arrays([(rec, 0)], 4, 24, batched_renderer(SimConfig.default(resolution=32)))
    assert w["rgb"].shape[:2] == (1, 4) and w["map_label"].any()
    b = collect_procedural(tmp_path / "b", 1, 32, 24, 0.25, seed0=3)
    assert (a / "000000.npz").read_bytes() == (b / "000000.npz").read_bytes()


def test_collect_refuses_to_collect_nothing(tmp_path):
    with pytest.raises(ValueError, match="nothing to collect"):
        main("train", str(tmp_path / "x"), "cpu", limit=0)
    assert not (tmp_path / "x").exists()

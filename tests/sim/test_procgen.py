"""Procedural houses: determinism, capacities, a connected floor clear of furniture, reachable
task objects, compatible initial placements, and valid episode starts."""

import jax
import numpy as np
import pytest

from escape_jax import categories as cat
from escape_jax.config import SimConfig
from escape_jax.sim import procgen, rooms, taskgen
from escape_jax.sim.state import OPEN_ONLY
from escape_jax.sim.tasks import goal_conditions
from escape_jax.sim.viewpoints import pose_views

CFG = SimConfig.tiny()
TB = cat.type_tables()
SEEDS = range(5)


def _nav_xz(scene):
    cells = np.argwhere(np.asarray(scene.nav))
    return cells, np.asarray(scene.grid_origin) + cells * CFG.cell


def _box(scene, o):
    pos, half = np.asarray(scene.obj_pos0[o]), np.asarray(scene.obj_half[o])
    return pos - half * [1, 0, 1], pos + half * [1, 2, 1]


def test_same_seed_same_scene_and_different_seed_differs():
    a, ia = procgen.generate_scene("Kitchen", 3, CFG)
    b, ib = procgen.generate_scene("Kitchen", 3, CFG)
    for x, y in zip(jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b)):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))
    assert ia.object_ids == ib.object_ids and ia.extra["parent"] == ib.extra["parent"]
    c, _ = procgen.generate_scene("Kitchen", 4, CFG)
    assert not np.array_equal(np.asarray(a.box_lo), np.asarray(c.box_lo))


@pytest.mark.parametrize("room", rooms.ROOM_TYPES)
def test_layouts_fit_capacities_and_floor_is_connected_and_clear(room):
    for seed in SEEDS:
        scene, info = procgen.generate_scene(room, seed, CFG)
        n_obj, n_box = int(scene.obj_valid.sum()), int(scene.box_valid.sum())
        assert n_obj <= CFG.max_objects and n_box <= CFG.max_boxes
        cells, xz = _nav_xz(scene)
        assert len(cells) >= 12 and procgen.connected(map(tuple, cells))
        # no navigable cell centre under (or within 0.15 m of) closed furniture on the floor
        lo, hi = np.asarray(scene.box_lo), np.asarray(scene.box_hi)
        owner = np.asarray(scene.box_obj)
        shell = {cat.TYPE_ID[t] for t in ("Floor", "Ceiling")}
        types = np.asarray(scene.obj_type)
        low = (np.asarray(scene.box_valid) & (lo[:, 1] < procgen.BLOCK_BELOW)
               & (np.asarray(scene.box_kind) != OPEN_ONLY)      # swung doors do not block
               & ~np.isin(types[owner], list(shell)))
        for p in xz:
            inside = ((lo[low, 0] - 0.15 < p[0]) & (p[0] < hi[low, 0] + 0.15)
                      & (lo[low, 2] - 0.15 < p[1]) & (p[1] < hi[low, 2] + 0.15))
            assert not inside.any(), f"{room}:{seed} nav cell {p} under furniture"


@pytest.mark.parametrize("room", rooms.ROOM_TYPES)
def test_everything_interactable_is_viewable_and_placements_are_compatible(room):
    for seed in SEEDS:
        scene, info = procgen.generate_scene(room, seed, CFG)
        _, xz = _nav_xz(scene)
        parent = info.extra["parent"]
        types = np.asarray(scene.obj_type)
        slice_of = np.asarray(scene.slice_of)
        for o in range(int(scene.obj_valid.sum())):
            t = types[o]
            if slice_of[o] >= 0:
                continue
            if TB["receptacle"][t] or TB["openable"][t] or TB["toggleable"][t] or TB["pickupable"][t]:
                assert pose_views(xz, *_box(scene, o), CFG).any(), f"{info.types[o]} unreachable"
            if TB["pickupable"][t]:
                p = parent[o]
                assert p >= 0 and TB["can_contain"][types[p], t], (info.types[o], p)
            if cat.SIM_TYPES[t] in cat.SLICE_OF:
                assert (slice_of == o).sum() == CFG.slices_per_object
        for f in np.flatnonzero(types == cat.TYPE_ID["Faucet"]):
            assert info.types[int(scene.basin_of[f])] in ("SinkBasin", "BathtubBasin")


def test_required_objects_and_furniture_are_present():
    scene, info = procgen.generate_scene("Bedroom", 1, CFG, require=("Book", "Book"),
                                         require_furniture=("Safe", "FloorLamp"),
                                         avoid_parent={"Book": ("Bed",)})
    assert info.types.count("Safe") >= 1 and info.types.count("FloorLamp") >= 1
    req = info.extra["required"]
    assert [info.types[i] for i in req] == ["Book", "Book"]
    assert all(info.types[info.extra["parent"][i]] != "Bed" for i in req)


def test_bad_input_raises_clear_errors():
    with pytest.raises(ValueError, match="unknown room type"):
        procgen.generate_scene("Garage", 0, CFG)
    with pytest.raises(ValueError, match="not a small pickupable"):
        procgen.generate_scene("Kitchen", 0, CFG, require=("Fridge",))
    with pytest.raises(ValueError, match="no Bathroom module provides"):
        procgen.generate_scene("Bathroom", 0, CFG, require_furniture=("Fridge",))
    with pytest.raises(ValueError, match="not valid in a Bathroom"):
        taskgen.sample_task("Bathroom", np.random.default_rng(0),
                            task_type="pick_heat_then_place_in_recep")


def test_sampled_tasks_follow_alfred_rules():
    rng = np.random.default_rng(0)
    for room in rooms.ROOM_TYPES:
        for _ in range(25):
            spec = taskgen.sample_task(room, rng)
            assert room in taskgen.GOALS_VALID[spec.task_type]
            tgt = spec.target_type
            if spec.parent_target:
                held = spec.mrecep_target or tgt
                assert TB["can_contain"][cat.TYPE_ID[spec.parent_target], cat.TYPE_ID[held]]
            if spec.object_sliced:
                assert spec.object_target in cat.SLICE_OF and (
                    "Knife" in spec.require or "ButterKnife" in spec.require)
            if spec.task_type == "pick_heat_then_place_in_recep":
                assert tgt in cat.HEATABLE and "Microwave" in spec.require_furniture
            if spec.task_type == "look_at_obj_in_light":
                assert spec.toggle_target in ("DeskLamp", "FloorLamp") and not spec.parent_target
            assert spec.goal.endswith(".") and spec.to_task() is not None


@pytest.mark.parametrize("task_type", cat.TASK_TYPES)
def test_episode_start_is_valid_and_goal_not_yet_met(task_type):
    room = taskgen.GOALS_VALID[task_type][-1]
    state, info, spec = procgen.generate_episode(room, 2, CFG, task_type=task_type)
    assert spec.task_type == task_type
    taskgen.check_task(spec, info)
    ix, iz = np.round((np.asarray(state.agent_xz) - np.asarray(state.scene.grid_origin)) / 0.25)
    assert bool(state.scene.nav[int(ix), int(iz)])
    assert int(state.yaw) % 90 == 0 and int(state.horizon) == 30
    assert not bool(state.obj_on.any())                  # lamps start off
    s, ts = goal_conditions(state, spec.to_task(), np.zeros(CFG.max_objects, bool))
    assert int(s) < int(ts)
    if task_type == "pick_clean_then_place_in_recep":
        dirty = np.asarray(state.obj_dirty)
        assert all(dirty[i] for i, t in enumerate(info.types) if t == spec.object_target)
    with pytest.raises(ValueError, match="needs"):
        taskgen.check_task(spec, type(info)(info.name, info.object_ids, ["Floor"] * len(info.types)))

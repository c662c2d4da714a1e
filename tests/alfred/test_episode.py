import copy

import numpy as np
import pytest

from escape_jax import categories as cat
from escape_jax.alfred import episode, sizes


def _start(built, traj):
    trajs, scene, info, cfg = built
    return episode.setup_episode_info(scene, info, traj, cfg)


def test_start_pose_and_object_poses(kitchen):
    trajs, scene, info, cfg = kitchen
    t = trajs[0]
    state, einfo = _start(kitchen, t)
    ia = t["scene"]["init_action"]
    np.testing.assert_allclose(np.asarray(state.agent_xz), [ia["x"], ia["z"]])
    assert int(state.yaw) == int(ia["rotation"]) % 360 and int(state.horizon) == int(ia["horizon"])
    assert abs(float(state.scene.floor_y) - (ia["y"] - 0.901)) < 0.03
    pos = np.asarray(state.obj_pos)
    for p in t["scene"]["object_poses"]:
        typ = p["objectName"].rsplit("_", 1)[0]
        i = einfo.index_of(sizes.pose_key(typ, p["position"]))
        assert einfo.types[i] == typ and bool(state.obj_active[i])
        # the anchor is the bottom centre of the object's box, around the ALFRED position
        assert abs(pos[i, 0] - p["position"]["x"]) < 0.12 and abs(pos[i, 2] - p["position"]["z"]) < 0.12
        assert pos[i, 1] <= p["position"]["y"] + 0.05
    n_poses = len(t["scene"]["object_poses"])
    movable = [i for i, ty in enumerate(einfo.types) if ty and "|" in einfo.object_ids[i]
               and einfo.object_ids[i].count("|") == 3 and ty in cat.PICKUPABLE | {"PaperTowelRoll", "ScrubBrush"}]
    assert len(movable) == n_poses


def test_parents_come_from_surfaces(kitchen):
    trajs, scene, info, cfg = kitchen
    state, einfo = _start(kitchen, trajs[0])
    par = np.asarray(state.obj_parent)
    tb = cat.type_tables()
    types = np.asarray(state.scene.obj_type)
    assert (par >= 0).sum() >= len(trajs[0]["scene"]["object_poses"]) // 2
    for o in np.flatnonzero(par >= 0):
        assert tb["receptacle"][types[par[o]]] and par[o] != o
    # the object the expert picks first lies in the receptacle the plan says it came from
    for h in trajs[0]["plan"]["high_pddl"]:
        pa = h["planner_action"]
        if pa["action"] == "PickupObject" and pa.get("coordinateReceptacleObjectId"):
            child = einfo.index_of(pa["objectId"])
            assert einfo.types[par[child]] == pa["coordinateReceptacleObjectId"][0]
            break


def test_toggles_and_dirty(bedroom, kitchen):
    trajs, scene, info, cfg = kitchen
    t = copy.deepcopy(trajs[0])
    t["scene"]["object_toggles"] = [{"objectType": "Faucet", "isOn": True}]
    t["scene"]["dirty_and_empty"] = True
    state, einfo = _start(kitchen, t)
    on = np.asarray(state.obj_on)
    types = [einfo.types[i] for i in range(len(einfo.types))]
    assert all(on[i] == (ty == "Faucet") for i, ty in enumerate(types) if ty)
    dirty = np.asarray(state.obj_dirty)
    assert any(dirty[i] for i, ty in enumerate(types) if ty in episode.DIRTYABLE)
    assert not any(dirty[i] for i, ty in enumerate(types) if ty and ty not in episode.DIRTYABLE)
    t["scene"]["dirty_and_empty"] = False
    state, _ = _start(kitchen, t)
    assert not np.asarray(state.obj_dirty).any()
    t["scene"]["object_toggles"] = [{"objectType": "Blender", "isOn": True}]
    with pytest.raises(ValueError, match="Blender"):
        _start(kitchen, t)


def test_slices_and_faucet_links(kitchen):
    trajs, scene, info, cfg = kitchen
    state, einfo = _start(kitchen, trajs[0])
    sl = np.asarray(state.scene.slice_of)
    assert (sl >= 0).any() and not np.asarray(state.obj_active)[sl >= 0].any()
    basin = np.asarray(state.scene.basin_of)
    faucets = [i for i, ty in enumerate(einfo.types) if ty == "Faucet"]
    assert faucets and all(einfo.types[basin[i]] == "SinkBasin" for i in faucets)


def test_wrong_floor_plan_is_an_error(kitchen, bedroom):
    trajs, scene, info, cfg = kitchen
    with pytest.raises(ValueError, match="FloorPlan302"):
        episode.setup_episode(scene, info, bedroom[0][0], cfg)


_SETUP_DIGEST = """
import hashlib, sys
import numpy as np
from tests.alfred.conftest import _built
from escape_jax.alfred import episode
trajs, scene, info, cfg = _built(sys.argv[1])
st = episode.setup_episode(scene, info, trajs[0], cfg)
h = hashlib.sha256()
for a in (st.obj_pos, st.obj_parent, st.scene.box_lo, st.scene.box_color):
    h.update(np.asarray(a).tobytes())
print(h.hexdigest())
"""


def test_build_and_setup_repeat_in_another_process(bedroom):
    """Scene building walks sets and dicts: another process, with another hash seed, builds
    and sets up the same episode to the bit."""
    import hashlib
    import os
    import subprocess
    import sys
    from pathlib import Path

    trajs, scene, info, cfg = bedroom
    st = episode.setup_episode(scene, info, trajs[0], cfg)
    h = hashlib.sha256()
    for a in (st.obj_pos, st.obj_parent, st.scene.box_lo, st.scene.box_color):
        h.update(np.asarray(a).tobytes())
    root = str(Path(__file__).resolve().parents[2])
    env = dict(os.environ, PYTHONHASHSEED="12345", PYTHONPATH=root)
    out = subprocess.run([sys.executable, "-c", _SETUP_DIGEST, info.name], env=env, cwd=root,
                         capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.split()[-1] == h.hexdigest()

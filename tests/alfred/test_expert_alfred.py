"""The expert on ALFRED episodes in ALFRED's style: the plan's instances, viewpoints near them."""

import gzip
import json

import numpy as np

from escape_jax.alfred.episode import setup_episode_info
from escape_jax.alfred.replay import resolve_object
from escape_jax.expert.planner import solve
from escape_jax.expert.run import alfred_instances, alfred_metrics
from escape_jax.sim.env import Env
from escape_jax.sim.tasks import task_from_pddl


def test_expert_uses_the_instances_alfred_used(bedroom):
    trajs, scene, info, cfg = bedroom
    env = Env(cfg)
    # two of the same type to move: which two was fixed when ALFRED generated the episode
    traj = next(t for t in trajs if t["task_type"] == "pick_two_obj_and_place")
    state, einfo = setup_episode_info(scene, info, traj, cfg)
    prefer = alfred_instances(traj, einfo)
    picked = {resolve_object(einfo, low["api_action"]["objectId"])
              for low in traj["plan"]["low_actions"]
              if low["api_action"]["action"] == "PickupObject"}
    assert len(picked) == 2 and picked <= prefer
    task = task_from_pddl(traj["task_type"], traj["pddl_params"])
    res = solve(state, einfo, task, env, prefer=prefer)
    assert res.success, res.error
    moved = np.flatnonzero(np.any(np.asarray(res.state.obj_pos) != np.asarray(state.obj_pos), -1))
    assert picked <= set(moved.tolist())


def test_lines_name_the_data_file_that_was_solved(tmp_path, bedroom):
    trajs, *_ = bedroom
    f = tmp_path / "mine.jsonl.gz"
    f.write_bytes(gzip.compress((json.dumps(trajs[0]) + "\n").encode()))
    lines = alfred_metrics(data=f)
    assert [m["split"] for m in lines] == [str(f)] * 2 and lines[0]["n"] == 1


def test_a_basin_named_twice_is_one_basin_seen_where_the_expert_saw_it(valid_seen):
    """FloorPlan403 (a double vanity): the plan's coordinates name the left basin 5 cm from the
    id its actions name. That is one basin, not two (a second one would take the puts its
    faucet never washes), and it keeps the hole the coordinates' box cuts in the counter: the
    fitted box alone lies under 11 cm of counter, hidden from every pose (issue 24 item 14)."""
    import jax.numpy as jnp

    from escape_jax import categories as cat
    from escape_jax.alfred import scenes
    from escape_jax.alfred.replay import instance_bbox
    from escape_jax.alfred.sizes import box_iou, id_pos, interactions
    from escape_jax.sim.actions import object_distance

    trajs = [t for t in valid_seen if t["scene"]["floor_plan"] == "FloorPlan403"]
    traj = next(t for t in trajs if t["task_type"] == "pick_clean_then_place_in_recep")
    cfg = scenes.alfred_config()
    scene, info = scenes.build_scene("FloorPlan403", trajs, cfg=cfg)
    twins = scenes.basin_twins(trajs, scenes.fixed_object_ids(trajs, scenes.load_layout(
        "FloorPlan403", None)["openable"]))
    (twin, named), = [(c, o) for c, o in twins.items() if "SinkBasin" in c]
    basins = [i for i, t in enumerate(info.types) if t == "SinkBasin"]
    near = [i for i in basins if np.hypot(*(id_pos(info.object_ids[i]) - id_pos(twin))[[0, 2]]) < 0.5]
    assert len(basins) == 2 and [info.object_ids[i] for i in near] == [named]

    state, einfo = setup_episode_info(scene, info, traj, cfg)
    env = Env(cfg)
    put = next(x for x in interactions(traj) if x["action"] == "PutObject" and x["type"] in cat.BASINS)
    o = resolve_object(einfo, put["target"])
    seen = state.replace(agent_xz=jnp.asarray(put["cam"][[0, 2]], jnp.float32),
                         yaw=jnp.int32(put["yaw"]), horizon=jnp.int32(put["horizon"]))
    box = instance_bbox(np.asarray(env.render(seen).instance), o)
    assert box is not None and box_iou(box, put["bbox"]) > 0.5            # seen where THOR's was
    assert float(object_distance(seen, jnp.int32(o), cfg.camera_height)) <= cfg.visibility_distance

    task = task_from_pddl(traj["task_type"], traj["pddl_params"])
    res = solve(state, einfo, task, env, prefer=alfred_instances(traj, einfo))
    assert res.success, res.error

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

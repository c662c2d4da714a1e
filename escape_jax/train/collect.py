"""Collect training trajectories the way the paper does: replay ALFRED's expert actions in the
re-created scenes and record frames' labels (DISCO-style replay, `escape_jax/alfred/replay.py`).

Each low action becomes a step (action, target object, current subgoal); the current subgoal of
a step is the next interaction of its high-level subgoal (action and target class), which is
what the monitor label asks about. Trajectories whose replay ends before its last action (ten
failures) are still recorded up to that point; the metadata says how far they got.
"""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

from escape_jax import categories as cat
from escape_jax.alfred import data as adata
from escape_jax.alfred.episode import setup_episode_info
from escape_jax.alfred.replay import _API_TO_ACTION, resolve_object
from escape_jax.alfred.scenes import alfred_config, build_plan_scene, plan_model
from escape_jax.config import SimConfig
from escape_jax.sim import actions as act
from escape_jax.sim.env import Env
from escape_jax.train.dataset import record_trajectory, write_records


def expert_steps(traj: dict, info) -> list[tuple[int, int, int, int]]:
    """[(action, target object, subgoal action, subgoal class)] of a trajectory's low actions."""
    lows = traj["plan"]["low_actions"]
    parsed = []
    for low in lows:
        api = low["api_action"]
        a = act.ACTION_ID[_API_TO_ACTION[api["action"]]]
        oid = api.get("receptacleObjectId") if a == act.PUT else api.get("objectId")
        target = -1
        if a in act.INTERACTIVE and oid:
            try:
                target = resolve_object(info, oid)
            except KeyError:
                target = -1
        parsed.append((a, target, low["high_idx"]))
    steps = []
    for i, (a, target, hi) in enumerate(parsed):
        sub_a, sub_c = act.STOP, cat.OTHER_CLASS
        for a2, t2, h2 in parsed[i:]:
            if h2 != hi:
                break
            if a2 in act.INTERACTIVE:
                sub_a = a2
                sub_c = cat.class_of_type(info.types[t2]) if t2 >= 0 else cat.OTHER_CLASS
                break
        steps.append((a, target, sub_a, sub_c))
    return steps


def collect_alfred(split: str, out: str | Path, resolution: int, grid: int, cell: float,
                   limit: int | None = None, data=None, layouts=None, every: int = 1) -> Path:
    """Record up to `limit` trajectories of `split` (every `every`-th one) into `out`."""
    trajs = adata.load_trajectories(split, data)
    chosen = [t for t in trajs[::every] if "plan" in t][:limit]
    by_plan = defaultdict(list)
    for t in trajs:
        by_plan[t["scene"]["floor_plan"]].append(t)
    cfg = alfred_config(SimConfig.default(resolution=resolution))
    env = Env(cfg)
    plans = {}

    def records():
        for traj in chosen:
            fp = traj["scene"]["floor_plan"]
            if fp not in plans:
                plans[fp] = build_plan_scene(plan_model(fp, by_plan[fp], layouts), cfg)
            scene, info = plans[fp]
            state, einfo = setup_episode_info(scene, info, traj, cfg)
            steps = expert_steps(traj, einfo)
            meta = {"source": "alfred", "split": split, "task_id": traj["task_id"],
                    "floor_plan": fp, "task_type": traj["task_type"],
                    "expert_length": len(steps), "resolution": resolution, "grid": grid}
            yield record_trajectory(env, state, steps, meta, grid=grid, cell=cell)

    return write_records(out, records(), total=len(chosen))


def main(split: str, out: str, preset: str, limit: int | None, data=None, layouts=None,
         every: int = 1) -> int:
    from escape_jax.model.config import MappingConfig

    m = MappingConfig.preset(preset)
    collect_alfred(split, out, m.image_size, m.grid_size, m.cell, limit, data, layouts, every)
    print(f"wrote {out}")
    return 0

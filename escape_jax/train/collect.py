"""Collect training trajectories the way the paper does: replay ALFRED's expert actions in the
re-created scenes and record frames' labels (DISCO-style replay, `escape_jax/alfred/replay.py`);
or, as extra data, record the expert planner's solutions of procedural episodes
(`collect_procedural`).

Each low action becomes a step (action, target object, current subgoal); the current subgoal of
a step is the next interaction of its high-level subgoal (action and target class). The
monitor label is every class manipulable within range (`sim.labels.monitor_label`).
Trajectories whose replay ends before its last action (ten failures) are still recorded up to
that point; the metadata says how far they got.
"""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

from escape_jax import categories as cat
from escape_jax.alfred import data as adata
from escape_jax.alfred.episode import setup_episode_info
from escape_jax.alfred.replay import api_step, resolve_object
from escape_jax.alfred.scenes import alfred_config, build_plan_scene, plan_model
from escape_jax.config import SimConfig
from escape_jax.errors import UserError
from escape_jax.records import record_trajectory, write_records
from escape_jax.sim import actions as act
from escape_jax.sim.env import Env


def expert_steps(traj: dict, info) -> list[tuple[int, int, int, int]]:
    """[(action, target object, subgoal action, subgoal class)] of a trajectory's low actions."""
    lows = traj["plan"]["low_actions"]
    parsed = []
    for low in lows:
        a, oid = api_step(low["api_action"], traj)
        target = -1
        if a.interactive and oid:
            try:
                target = resolve_object(info, oid)
            except KeyError:
                target = -1
        parsed.append((a, target, low["high_idx"]))
    steps = []
    for i, (a, target, hi) in enumerate(parsed):
        sub_a, sub_c = act.Action.STOP, cat.OTHER_CLASS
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


def planner_steps(actions, targets, types) -> list[tuple[int, int, int, int]]:
    """The expert planner's executed (action, mask) list as `expert_steps` rows. Without
    ALFRED's high-level subgoals, the subgoal of an interaction is itself and that of a
    navigation action is none (Stop, "other"), as in ALFRED's GotoLocation subgoals."""
    steps = []
    for (a, _), t in zip(actions, targets):
        a = act.ACTION_ID[a] if isinstance(a, str) else int(a)
        if a in act.INTERACTIVE and t >= 0:
            steps.append((a, t, a, cat.class_of_type(types[t])))
        else:
            steps.append((a, -1, act.Action.STOP, cat.OTHER_CLASS))
    return steps


def collect_procedural(out: str | Path, n: int, resolution: int, grid: int, cell: float,
                       seed0: int = 0) -> Path:
    """Record the expert's solutions of `n` procedural episodes (room types in turn, seeds
    from `seed0`, as `escape expert --procedural`) into `out`, in ALFRED scenes' slot sizes
    so that both kinds of record share one dataset. Unsolved episodes are left out."""
    from escape_jax.expert.planner import solve
    from escape_jax.sim import rooms
    from escape_jax.sim.procgen import generate_episode

    cfg = alfred_config(SimConfig.default(resolution=resolution))
    env = Env(cfg)

    def records():
        for k in range(n):
            room = rooms.ROOM_TYPES[k % len(rooms.ROOM_TYPES)]
            seed = seed0 + k // len(rooms.ROOM_TYPES)
            state, info, spec = generate_episode(room, seed, cfg)
            res = solve(state, info, spec, env)
            if not res.success:
                continue
            steps = planner_steps(res.actions, res.targets, info.types)
            meta = {"source": "procedural", "room": room, "seed": seed,
                    "task_type": spec.task_type, "expert_length": len(steps),
                    "resolution": resolution, "grid": grid}
            yield record_trajectory(env, state, steps, meta, grid=grid, cell=cell)

    return write_records(out, records(), total=n)


def main(split: str, out: str, preset: str, limit: int | None, data=None, layouts=None,
         every: int = 1, procedural: int = 0) -> int:
    from escape_jax.model.config import MappingConfig

    if limit == 0 and not procedural:
        raise UserError("nothing to collect: --limit 0 and no --procedural episodes")
    m = MappingConfig.preset(preset)
    if limit != 0:
        collect_alfred(split, out, m.image_size, m.grid_size, m.cell, limit, data, layouts, every)
    if procedural:
        collect_procedural(out, procedural, m.image_size, m.grid_size, m.cell)
    print(f"wrote {out}")
    return 0

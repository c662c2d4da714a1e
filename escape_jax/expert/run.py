"""Running the expert over episodes and reporting its figures (`escape expert`).

  expert_solve_rate     solved ALFRED-derived episodes / episodes (goal >= 0.98)
  expert_length_ratio   mean expert length / mean ALFRED L* (len(plan.low_actions)) over the
                        solved episodes (goal 0.85 .. 1.15)
  expert_procedural_solve_rate   the same solve rate on procedural episodes (room types in turn)

Instances (`instances`): "alfred" (the default), the instances ALFRED's expert interacted with
(from the episode's plan) first, or "nearest", the expert's own greedy choice by estimated path
cost; only the former compares routes with L* on equal terms, since which of three knives or
counters an episode uses was fixed when ALFRED generated it.
"""

from __future__ import annotations

import json
import time

from escape_jax.config import SimConfig
from escape_jax.errors import UserError
from escape_jax.expert.planner import NEAR_WEIGHT, ExpertResult, solve
from escape_jax.sim import rooms


INSTANCES = ("nearest", "alfred")


def alfred_instances(traj: dict, info) -> frozenset:
    """Scene slots of the objects and receptacles ALFRED's expert interacted with (a slice
    stands for its whole, which is what gets chosen); ids the scene lacks are skipped."""
    from escape_jax.alfred.replay import resolve_object

    out = set()
    for low in traj["plan"]["low_actions"]:
        api = low["api_action"]
        for key in ("objectId", "receptacleObjectId"):
            oid = api.get(key)
            if not oid:
                continue
            if "Sliced" in oid.rsplit("|", 1)[-1]:
                oid = oid.rsplit("|", 1)[0]
            try:
                out.add(resolve_object(info, oid))
            except KeyError:
                continue
    return frozenset(out)


def run_expert(state, info, task, env, prefer=frozenset(), near_weight: float = NEAR_WEIGHT
               ) -> dict:
    """Solve one episode; a JSON-ready summary (success, length, goal conditions, failures)."""
    res: ExpertResult = solve(state, info, task, env, prefer=prefer, near_weight=near_weight)
    return {"success": bool(res.success), "length": res.length, "goal": list(res.goal),
            "failures": res.failures, "error": res.error}


def alfred_episodes(data=None, layouts=None, split="valid_seen", limit=None, cfg=None,
                    stride: int = 1):
    """Yield (trajectory, start state, episode SceneInfo, Task, cfg) for ALFRED-derived scenes
    (every `stride`-th trajectory of the split, at most `limit`), building each plan once."""
    from escape_jax.alfred.data import load_trajectories
    from escape_jax.alfred.episode import setup_episode_info
    from escape_jax.alfred.scenes import alfred_config, build_scene
    from escape_jax.sim.tasks import task_from_pddl

    cfg = alfred_config(cfg)
    if stride < 1:
        raise UserError(f"stride must be >= 1, got {stride}")
    trajs = load_trajectories(split, data, None if stride > 1 else limit)[::stride][:limit]
    built: dict = {}
    for traj in trajs:
        fp = traj["scene"]["floor_plan"]
        if fp not in built:
            same = [t for t in trajs if t["scene"]["floor_plan"] == fp]
            built = {fp: build_scene(fp, same, layouts, cfg)}   # keep one plan in memory
        scene, info = built[fp]
        state, einfo = setup_episode_info(scene, info, traj, cfg)
        yield traj, state, einfo, task_from_pddl(traj["task_type"], traj["pddl_params"]), cfg


def alfred_metrics(data=None, layouts=None, split="valid_seen", limit=None, cfg=None,
                   log=None, stride: int = 1, instances: str = "alfred",
                   near_weight: float = NEAR_WEIGHT) -> list[dict]:
    from escape_jax.sim.env import Env

    from escape_jax.alfred.data import source_name

    if instances not in INSTANCES:
        raise UserError(f"instances must be one of {INSTANCES}, got {instances!r}")
    source = source_name(split, data)
    envs: dict = {}
    n = solved = 0
    ours, theirs = [], []
    t0 = time.time()
    for traj, state, info, task, ecfg in alfred_episodes(data, layouts, split, limit, cfg, stride):
        env = envs.setdefault(ecfg, Env(ecfg))
        prefer = alfred_instances(traj, info) if instances == "alfred" else frozenset()
        r = run_expert(state, info, task, env, prefer, near_weight)
        n += 1
        if r["success"]:
            solved += 1
            ours.append(r["length"])
            theirs.append(len(traj["plan"]["low_actions"]))
        if log:
            log({"task_id": traj.get("task_id", ""), "task_type": traj["task_type"],
                 "L*": len(traj["plan"]["low_actions"]), **r})
    if n == 0:
        raise UserError(f"no {source} episodes to solve")
    ratio = (sum(ours) / len(ours)) / (sum(theirs) / len(theirs)) if ours else float("nan")
    return [
        {"name": "expert_solve_rate", "value": solved / n, "unit": "fraction", "n": n,
         "split": source, "stride": stride, "instances": instances,
         "near_weight": near_weight, "goal": ">= 0.98",
         "seconds": round(time.time() - t0, 1)},
        {"name": "expert_length_ratio", "value": ratio, "unit": "ratio", "n": len(ours),
         "split": source, "instances": instances, "goal": "0.85 .. 1.15",
         "expert_mean": sum(ours) / max(len(ours), 1),
         "alfred_mean": sum(theirs) / max(len(theirs), 1)},
    ]


def procedural_metrics(n: int, cfg: SimConfig | None = None, seed0: int = 0, log=None,
                       env=None) -> list[dict]:
    """Solve rate of the expert on `n` procedural episodes (room types in turn, seeds from
    seed0); `env` (an Env of `cfg`) may be passed to reuse its compiled step."""
    from escape_jax.sim.env import Env
    from escape_jax.sim.procgen import generate_episode

    cfg = cfg or (env.cfg if env is not None else SimConfig.default())
    if env is not None and env.cfg != cfg:
        raise ValueError("env was built for another config than cfg")
    env = env or Env(cfg)
    solved, lengths = 0, []
    t0 = time.time()
    for k in range(n):
        room = rooms.ROOM_TYPES[k % len(rooms.ROOM_TYPES)]
        state, info, spec = generate_episode(room, seed0 + k // len(rooms.ROOM_TYPES), cfg)
        r = run_expert(state, info, spec, env)
        solved += r["success"]
        lengths.append(r["length"])
        if log:
            log({"room": room, "seed": seed0 + k // len(rooms.ROOM_TYPES),
                 "task_type": spec.task_type,
                 "goal_text": spec.goal, **r})
    return [{"name": "expert_procedural_solve_rate", "value": solved / max(n, 1),
             "unit": "fraction", "n": n, "mean_length": sum(lengths) / max(n, 1),
             "seconds": round(time.time() - t0, 1)}]


def main(data=None, layouts=None, split="valid_seen", limit=None, as_json=False,
         procedural=0, stride: int = 1, instances: str = "alfred",
         near_weight: float = NEAR_WEIGHT) -> int:
    """`escape expert`: ALFRED-derived episodes of `split` (at most `limit`; 0 skips them),
    plus `procedural` procedural episodes; prints one line per figure."""
    if limit == 0 and not procedural:
        raise UserError("nothing to run: --limit 0 and no --procedural episodes")
    lines = [] if limit == 0 else alfred_metrics(data, layouts, split, limit, stride=stride,
                                                    instances=instances, near_weight=near_weight)
    if procedural:
        lines += procedural_metrics(procedural)
    for line in lines:
        if as_json:
            print(json.dumps(line))
        else:
            extra = ", ".join(f"{k}={v}" for k, v in line.items() if k not in ("name", "value"))
            print(f"{line['name']}: {line['value']:.4f} ({extra})")
    return 0

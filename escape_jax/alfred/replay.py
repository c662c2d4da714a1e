"""Replaying ALFRED's expert trajectories in the re-created scenes: how faithful are they?

Each trajectory's low actions run through the simulator's own step (`sim.actions.apply_action`):
navigation as recorded, and each interaction with the *true* mask of the object its objectId
names (`frame.instance == index`), as DISCO's replay does with THOR's masks. Two figures:

  * `replay_success`: the fraction of trajectories whose goal conditions all hold at the end
    (ALFRED's success), with the first failed action and its error for every failure;
  * `bbox_iou`: per interaction type, the mean IoU between the target's 2D box in our frame (from
    the instance image, before the action) and the box the expert recorded in THOR.

Only interaction frames are rendered (300x300); navigation only updates the pose.
"""

from __future__ import annotations

import dataclasses
import functools
import time
from collections import defaultdict
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from escape_jax import categories as cat
from escape_jax.alfred import sizes
from escape_jax.alfred.episode import setup_episode_info
from escape_jax.alfred.scenes import alfred_config, build_plan_scene, load_plan, plan_model
from escape_jax.config import SimConfig
from escape_jax.errors import UserError
from escape_jax.sim import actions as act
from escape_jax.sim.builder import SceneInfo
from escape_jax.sim.tasks import goal_conditions, task_from_pddl, visible_objects


def api_step(api: dict, traj: dict) -> tuple[act.Action, str | None]:
    """(action, target objectId) of one of the `api_action`s of trajectory `traj`; a THOR call
    the simulator does not have is a UserError."""
    a = act.API_ACTION.get(api["action"])
    if a is None:
        raise UserError(f"{traj.get('task_id')}: unknown api action {api['action']!r}")
    return a, api.get("receptacleObjectId" if a == act.Action.PUT else "objectId")


def resolve_object(info: SceneInfo, object_id: str) -> int:
    """The scene slot an ALFRED objectId names: exact, else the nearest of the same type within
    3 cm in x, z and 10 cm in y (THOR rounds some positions differently and names a few fixtures
    at two heights), else a slice of that whole (slice k -> slot k mod n)."""
    ids = info.object_ids
    if object_id in ids:
        return ids.index(object_id)
    parts = object_id.split("|")
    if len(parts) == 5 and "Sliced" in parts[4]:
        whole = resolve_object(info, "|".join(parts[:4]))
        stem = ids[whole] + "|" + parts[4].rsplit("_", 1)[0] + "_"
        slices = [i for i, s in enumerate(ids) if s.startswith(stem)]
        if not slices:
            raise KeyError(f"{object_id}: its whole has no slice slots in {info.name}")
        k = int(parts[4].rsplit("_", 1)[1]) - 1
        return slices[k % len(slices)]
    typ, pos = sizes.id_type(object_id), sizes.id_pos(object_id)
    best, best_d = -1, 1e9
    for i, s in enumerate(ids):
        if s.count("|") != object_id.count("|") or info.types[i] != typ:
            continue
        d = np.abs(sizes.id_pos(s) - pos)
        if d[0] < 0.03 and d[2] < 0.03 and d[1] < 0.1 and d.sum() < best_d:
            best, best_d = i, float(d.sum())
    if best < 0:
        raise KeyError(f"objectId {object_id!r} is not in scene {info.name}")
    return best


def _pick_slice(info: SceneInfo, obj: int, instance: np.ndarray, bbox) -> int:
    """Our slice slots are not THOR's slices: among the slots of the same whole, take the one
    the expert's recorded box covers most (as ALFRED resolves a mask to an instance), else the
    one most in view."""
    stem = info.object_ids[obj].rsplit("_", 1)[0] + "_"
    slots = [i for i, s in enumerate(info.object_ids) if s.startswith(stem)]
    x1, y1, x2, y2 = [int(v) for v in bbox]
    crop = instance[max(y1, 0):y2 + 1, max(x1, 0):x2 + 1]
    counts = [(int((crop == i).sum()), -k, i) for k, i in enumerate(slots)]
    best = max(counts)
    if best[0] > 0:
        return best[2]
    anywhere = [(int((instance == i).sum()), -k, i) for k, i in enumerate(slots)]
    best = max(anywhere)          # else the slice of that whole most in view
    return best[2] if best[0] > 0 else obj


@functools.lru_cache(maxsize=4)
def _kernels(cfg: SimConfig):
    from escape_jax.sim.render import render_state

    blank = jnp.zeros((cfg.resolution, cfg.resolution), bool)
    none = jnp.full((cfg.resolution, cfg.resolution), -1, jnp.int32)

    @jax.jit
    def nav(state, a):
        return act.apply_action(state, a, blank, none, cfg)

    @jax.jit
    def interact(state, a, obj, instance):
        return act.apply_action(state, a, instance == obj, instance, cfg)

    @jax.jit
    def render(state):
        f = render_state(state, cfg)
        return f.instance

    @jax.jit
    def goal(state, task, instance):
        return goal_conditions(state, task, visible_objects(state, instance, cfg))

    return nav, interact, render, goal


def instance_bbox(instance: np.ndarray, obj: int):
    ys, xs = np.nonzero(instance == obj)
    if len(xs) == 0:
        return None
    return np.array([xs.min(), ys.min(), xs.max(), ys.max()], np.float32)


@dataclasses.dataclass
class TrajResult:
    task_id: str
    floor_plan: str
    success: bool
    satisfied: int
    total: int
    first_failure: dict | None
    ious: list   # (action, target type, iou)


def replay_one(scene, info: SceneInfo, traj: dict, cfg: SimConfig) -> TrajResult:
    """Replay one trajectory's expert actions from its episode start."""
    nav, interact, render, goal = _kernels(cfg)
    state, einfo = setup_episode_info(scene, info, traj, cfg)
    first, ious = None, []
    for i, low in enumerate(traj["plan"]["low_actions"]):
        action, target = api_step(low["api_action"], traj)
        name, a = action.alfred, jnp.int32(action)
        if not action.interactive:
            state, ok, err = nav(state, a)
            ok, msg = bool(ok), act.Error(int(err)).message
        else:
            try:
                obj = resolve_object(einfo, target)
            except KeyError as e:
                obj, msg = -1, str(e)
            if obj < 0:
                ok = False
            else:
                instance = render(state)
                rec = low["discrete_action"].get("args", {}).get("bbox")
                if einfo.types[obj] in cat.SLICED_TYPES and rec is not None:
                    obj = _pick_slice(einfo, obj, np.asarray(instance), rec)
                box = instance_bbox(np.asarray(instance), obj)
                if rec is not None and len(rec) == 4:
                    ious.append((name, sizes.id_type(target),
                                 0.0 if box is None else float(sizes.box_iou(box, rec))))
                state, ok, err = interact(state, a, jnp.int32(obj), instance)
                ok, msg = bool(ok), act.Error(int(err)).message
        if not ok and first is None:
            first = {"index": i, "action": name, "target": target, "error": msg}
    task = task_from_pddl(traj["task_type"], traj["pddl_params"])
    s, ts = goal(state, task, render(state))
    s, ts = int(s), int(ts)
    return TrajResult(traj.get("task_id", ""), traj["scene"]["floor_plan"], s == ts, s, ts, first, ious)


def replay(trajs: list[dict], layouts=None, cfg: SimConfig | None = None, limit: int | None = None,
           scene_trajs: list[dict] | None = None, split: str = "", progress: bool = False,
           plans: str | Path | None = None) -> dict:
    """Replay up to `limit` trajectories; scenes are built per floor plan from `scene_trajs`
    (default: the replayed trajectories themselves), or read from `plans/<FloorPlanN>.json`
    (written by `scenes.build_all`) where that file exists. Returns the report dict with the
    JSON metric lines under "metrics" and every failure under "failures"."""
    cfg = alfred_config(cfg)
    if cfg.resolution != sizes.IMAGE:
        raise ValueError(f"replay compares with ALFRED's 300x300 boxes: resolution must be 300, "
                         f"got {cfg.resolution}")
    trajs = [t for t in trajs if "plan" in t][:limit]
    pool = defaultdict(list)
    for t in (scene_trajs if scene_trajs is not None else trajs):
        pool[t["scene"]["floor_plan"]].append(t)
    results, built = [], {}
    t0 = time.time()
    for k, t in enumerate(sorted(trajs, key=lambda t: t["scene"]["floor_plan"])):
        fp = t["scene"]["floor_plan"]
        if fp not in built:
            built.clear()
            cached = Path(plans) / f"{fp}.json" if plans else None
            if cached is not None and cached.exists():
                built[fp] = build_plan_scene(load_plan(cached), cfg)
            else:
                built[fp] = build_plan_scene(plan_model(fp, pool[fp] or [t], layouts), cfg)
        scene, info = built[fp]
        results.append(replay_one(scene, info, t, cfg))
        if progress and (k + 1) % 10 == 0:
            ok = np.mean([r.success for r in results])
            print(f"  {k + 1}/{len(trajs)} replayed, success {ok:.3f}, {time.time() - t0:.0f}s", flush=True)
    return report(results, split)


def report(results: list[TrajResult], split: str) -> dict:
    n = len(results)
    value = float(np.mean([r.success for r in results])) if n else 0.0
    metrics = [{"name": "replay_success", "split": split, "value": round(value, 4),
                "unit": "fraction", "n": n}]
    by = defaultdict(list)
    for r in results:
        for a, _, iou in r.ious:
            by[a].append(iou)
    for a in sorted(by):
        metrics.append({"name": "bbox_iou", "split": split, "action": a,
                        "value": round(float(np.mean(by[a])), 4), "unit": "IoU", "n": len(by[a])})
    failures = [{"task_id": r.task_id, "floor_plan": r.floor_plan, "satisfied": r.satisfied,
                 "total": r.total, "first_failure": r.first_failure}
                for r in results if not r.success]
    by_type = defaultdict(list)
    for r in results:
        for a, typ, iou in r.ious:
            by_type[f"{a}:{typ}"].append(iou)
    per_type = {k: [round(float(np.mean(v)), 3), len(v)] for k, v in sorted(by_type.items())}
    return {"metrics": metrics, "failures": failures, "iou_by_type": per_type}


def run(split: str = "valid_seen", data=None, layouts=None, limit: int | None = None,
        pool: bool = False, cfg: SimConfig | None = None, progress: bool = False,
        stride: int = 1, plans: str | Path | None = None) -> dict:
    """`escape alfred replay`: replay a split's experts (every `stride`-th, at most `limit`).
    With `pool`, each floor plan's scene is built from every trajectory at hand for it (the
    vendored train and valid_seen plus the replayed split; slower), else from the replayed
    trajectories alone (what an unseen split allows)."""
    from escape_jax.alfred.data import load_trajectories, source_name

    trajs = load_trajectories(split, data)[::stride]
    if limit is not None:
        trajs = trajs[:limit]
    scene_trajs = None
    if pool:
        plans = {t["scene"]["floor_plan"] for t in trajs}
        seen = {t.get("task_id") for t in trajs}
        scene_trajs = list(trajs)
        for source in ("train", "valid_seen"):
            for t in load_trajectories(source):
                if t["scene"]["floor_plan"] in plans and t.get("task_id") not in seen:
                    scene_trajs.append(t)
                    seen.add(t.get("task_id"))
    return replay(trajs, layouts, cfg, None, scene_trajs=scene_trajs,
                  split=source_name(split, data), progress=progress, plans=plans)

"""Batched episode evaluation: B agents in lockstep, one JSON line per finished episode.

Rendering, the action step and the perception step run batched (`vmap` inside one jitted call
each); each episode's policy runs in Python. A finished episode's lane takes the next episode
at once, so the batch stays full. Every lane is a pure function of its episode and seed, so a
batched run and B = 1 give each episode the same actions (tested).

The JSON lines file is the source of truth: `run` appends a line as each episode ends (a crash
loses at most the episodes in flight), skips the episodes already there with `resume`, and a
`shard` (i, n) runs every n-th selected episode from the i-th; `merge` combines the shards.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import time
import zlib
from pathlib import Path
from typing import Callable, Iterable

import jax
import jax.numpy as jnp
import numpy as np

from escape_jax import categories as cat
from escape_jax.errors import UserError
from escape_jax.sim.actions import Error

CODES = {"MoveAhead_25": "M", "RotateLeft_90": "L", "RotateRight_90": "R", "LookUp_15": "U",
         "LookDown_15": "D", "PickupObject": "P", "PutObject": "T", "OpenObject": "O",
         "CloseObject": "C", "ToggleObjectOn": "N", "ToggleObjectOff": "F",
         "SliceObject": "S", "Stop": "X"}
FIELDS = ("task_type", "object_target", "parent_target", "mrecep_target", "toggle_target",
          "object_sliced")
FAILURES = ("language error", "object not found", "navigation collision", "interaction failure",
            "other")
# the simulator's error ids by name, lower case (sim.actions.Error): a line's interaction_errors
ERROR_NAMES = tuple(e.name.lower() for e in Error)


@dataclasses.dataclass(frozen=True)
class EpisodeSpec:
    """One episode: a task, its instruction, and how to build its start state."""

    id: str
    split: str
    task_type: str
    pddl_params: dict = dataclasses.field(compare=False)
    goal: str = ""
    steps: tuple[str, ...] = ()
    expert_length: int = 0            # L*: ALFRED's expert low actions (0: unknown)
    task_id: str = ""
    ann_index: int = 0
    floor_plan: str = ""
    start: Callable | None = dataclasses.field(default=None, compare=False, repr=False)

    @property
    def truth(self) -> dict:
        p = self.pddl_params
        return {"task_type": self.task_type, "object_target": p.get("object_target", ""),
                "parent_target": p.get("parent_target", "") or "",
                "mrecep_target": p.get("mrecep_target", "") or "",
                "toggle_target": p.get("toggle_target", "") or "",
                "object_sliced": bool(p.get("object_sliced", False))}


# -- episodes of a split ------------------------------------------------------------------------
class AlfredScenes:
    """Start states of ALFRED episodes; each floor plan is built once, from all the split's
    trajectories in it (so a scene does not depend on which episodes are selected)."""

    def __init__(self, trajs: list[dict], layouts=None, cfg=None):
        from escape_jax.alfred.scenes import alfred_config

        self.cfg = alfred_config(cfg)
        self.layouts = layouts
        self.by_plan: dict[str, list[dict]] = {}
        for t in trajs:
            self.by_plan.setdefault(t["scene"]["floor_plan"], []).append(t)
        self._built: dict = {}

    def start(self, traj: dict):
        from escape_jax.alfred.episode import setup_episode_info
        from escape_jax.alfred.scenes import build_scene

        fp = traj["scene"]["floor_plan"]
        if fp not in self._built:
            if len(self._built) >= 8:
                self._built.pop(next(iter(self._built)))
            self._built[fp] = build_scene(fp, self.by_plan[fp], self.layouts, self.cfg)
        scene, info = self._built[fp]
        return setup_episode_info(scene, info, traj, self.cfg)[0]


def alfred_specs(split: str = "valid_seen", data=None, layouts=None, cfg=None):
    """(every episode of the split in file order, the simulator config): one per (trajectory,
    human annotation). With `data`, the split is named after the file or folder given."""
    from escape_jax.alfred.data import episodes, load_trajectories

    trajs = load_trajectories(split, data)
    if not trajs:
        raise UserError(f"split {split!r} holds no trajectories")
    scenes = AlfredScenes(trajs, layouts, cfg)
    name = split if data is None else Path(data).name
    out = []
    for e in episodes(trajs):
        traj = e.traj
        out.append(EpisodeSpec(
            id=f"{e.task_id}:{e.ann_index}", split=name, task_type=e.task_type,
            pddl_params=e.pddl_params, goal=e.goal, steps=e.steps,
            expert_length=e.expert_length, task_id=e.task_id, ann_index=e.ann_index,
            floor_plan=e.floor_plan, start=lambda traj=traj: scenes.start(traj)))
    return out, scenes.cfg


def procedural_specs(n: int, cfg, seed0: int = 0, task_types=None):
    """n procedural episodes (room types in turn); `task_types` cycles given task types."""
    from escape_jax.sim import rooms
    from escape_jax.sim.procgen import generate_episode

    out = []
    for k in range(n):
        room = rooms.ROOM_TYPES[k % len(rooms.ROOM_TYPES)]
        tt = None if task_types is None else task_types[k % len(task_types)]
        seed = seed0 + k

        def start(room=room, seed=seed, tt=tt):
            return generate_episode(room, seed, cfg, task_type=tt)[0]

        spec = generate_episode(room, seed, cfg, task_type=tt)[2]
        out.append(EpisodeSpec(id=f"{room}:{seed}", split="procedural", task_type=spec.task_type,
                               pddl_params=spec.pddl_params, goal=spec.goal, task_id=f"{room}:{seed}",
                               floor_plan=room, start=start))
    return out


def select(specs: list, n: int | None = None, shard: tuple[int, int] = (0, 1)) -> list:
    """`n` episodes evenly spread over the list (all when None), then the shard's part."""
    i, parts = shard
    if parts < 1 or not 0 <= i < parts:
        raise UserError(f"shard {i}/{parts}: need 0 <= i < n")
    if n is not None:
        if n < 1:
            raise UserError(f"--episodes must be >= 1, got {n}")
        n = min(n, len(specs))
        specs = [specs[int(k * len(specs) / n)] for k in range(n)]
    return specs[i::parts]


def parse_shard(text: str) -> tuple[int, int]:
    """'i/n' -> (i, n), with a clear error."""
    try:
        i, n = (int(v) for v in text.split("/"))
    except ValueError:
        raise UserError(f"--shard must be i/n (e.g. 0/4), got {text!r}") from None
    select([], None, (i, n))
    return i, n


def episode_seed(seed: int, spec_id: str) -> int:
    """The policy seed of one episode: a function of the run's seed and the episode only."""
    return zlib.crc32(f"{seed}:{spec_id}".encode())


# -- language -----------------------------------------------------------------------------------
def subgoal_plans(specs, language: str = "parser", instructions: str = "steps",
                  parser_dir=None) -> list[dict]:
    """Per episode: {"subgoals", "task_type", "parse", "parse_correct", "error"}."""
    from escape_jax.language.templates import expand_params

    if language not in ("parser", "oracle"):
        raise UserError(f"--language must be parser or oracle, got {language!r}")
    if instructions not in ("steps", "goal"):
        raise UserError(f"--instructions must be steps or goal, got {instructions!r}")
    if language == "oracle":
        return [{"subgoals": expand_params(s.task_type, s.pddl_params), "task_type": s.task_type,
                 "parse": None, "parse_correct": True, "error": ""} for s in specs]
    from escape_jax.language.api import parse_many

    out: list[dict | None] = [None] * len(specs)
    todo = []
    for i, s in enumerate(specs):
        todo.append(i)
    try:
        parses = parse_many([specs[i].goal for i in todo],
                            [list(specs[i].steps) if instructions == "steps" and specs[i].steps
                             else None for i in todo], parser_dir=parser_dir)
    except ValueError:              # one bad goal: parse them one at a time to name it
        parses = []
        for i in todo:
            try:
                parses += parse_many([specs[i].goal], [list(specs[i].steps) if instructions ==
                                                       "steps" and specs[i].steps else None],
                                     parser_dir=parser_dir)
            except ValueError as e:
                parses.append(e)
    for i, p in zip(todo, parses):
        if isinstance(p, Exception):
            out[i] = {"subgoals": (), "task_type": "", "parse": None, "parse_correct": False,
                      "error": str(p)}
            continue
        fields = {f: getattr(p, f) for f in FIELDS}
        out[i] = {"subgoals": p.subgoals, "task_type": p.task_type, "parse": fields,
                  "parse_correct": fields == specs[i].truth, "error": ""}
    return out


# -- our expert's length beside ALFRED's ---------------------------------------------------------
class ExpertLengths:
    """Our full-knowledge expert's (success, length) per task, cached in a JSON lines file."""

    def __init__(self, path: Path | None):
        self.path = path
        self.known: dict[str, dict] = {}
        if path is not None and path.exists():
            for line in path.read_text().splitlines():
                if line.strip():
                    rec = json.loads(line)
                    self.known[rec["task_id"]] = rec

    def ensure(self, specs, env, quiet: bool = True) -> None:
        from escape_jax.expert.planner import solve
        from escape_jax.progress import Progress
        from escape_jax.sim.tasks import task_from_pddl

        todo = {s.task_id: s for s in specs if s.task_id not in self.known}
        if not todo:
            return
        with Progress(len(todo), "our expert on the tasks", quiet=quiet) as bar:
            for tid, s in todo.items():
                res = solve(s.start(), None, task_from_pddl(s.task_type, s.pddl_params), env)
                rec = {"task_id": tid, "success": bool(res.success), "length": res.length,
                       "goal": list(res.goal)}
                self.known[tid] = rec
                if self.path is not None:
                    self.path.parent.mkdir(parents=True, exist_ok=True)
                    with self.path.open("a") as f:
                        f.write(json.dumps(rec) + "\n")
                bar.update(1)


def expert_lines(specs, cache: ExpertLengths, split: str) -> list[dict]:
    """The expert's episode lines (full knowledge, true parameters) from the cache, for the
    same metrics as the agent's: its length is its step count, ALFRED's L* the reference."""
    out = []
    for s in specs:
        rec = cache.known[s.task_id]
        sat, tot = rec["goal"]
        line = {"id": s.id, "split": split, "task_id": s.task_id, "ann_index": s.ann_index,
                "floor_plan": s.floor_plan, "task_type": s.task_type, "perception": "expert",
                "success": bool(rec["success"]), "goal_satisfied": sat, "goal_total": tot,
                "steps": rec["length"], "expert_length": s.expert_length or rec["length"],
                "parse_correct": True, "ended_by": "stop", "target_seen": True,
                "nav_failures": 0, "interaction_failures": 0}
        line["failure"] = None if line["success"] else "other"
        out.append(line)
    return out


# -- the lockstep loop ------------------------------------------------------------------------------
@dataclasses.dataclass
class _Lane:
    spec: EpisodeSpec
    plan: dict
    agent: object
    task: object
    t0: float
    actions: list = dataclasses.field(default_factory=list)
    moved: int = 0
    video: object = None
    in_view: set = dataclasses.field(default_factory=set)   # subgoals whose target was in view
    in_view_steps: int = 0
    acting: bool = False          # this step's action is an interaction with a mask
    acted: int = 0                # interactions that succeeded
    acted_other: int = 0          # ... on an object of none of the classes it meant (the
                                  # subgoal's targets, or the receptacle a search opens)
    errors: dict = dataclasses.field(default_factory=dict)   # failed interactions by error
    failed_other: int = 0         # failed interactions whose mask was on another class


def failure_category(line: dict) -> str | None:
    """The paper's failure analysis, from an episode line: None for a success."""
    if line["success"]:
        return None
    if not line["parse_correct"]:
        return "language error"
    if line["ended_by"] == "stop":             # every subgoal done, the goal not met
        return "interaction failure"
    if line["ended_by"] == "give_up" or not line["target_seen"]:
        return "object not found"
    if line["nav_failures"] >= max(1, line["interaction_failures"]):
        return "navigation collision"
    if line["interaction_failures"]:
        return "interaction failure"
    return "other"


def run(specs: list, perception, *, language: str = "parser", instructions: str = "steps",
        aep: bool = True, seed: int = 0, batch: int = 8, sim_cfg=None, policy_cfg=None,
        parser_dir=None, expert: ExpertLengths | None = None, on_line=None,
        video_dir=None, progress=None) -> list[dict]:
    """Evaluate `specs` with B = `batch` lanes; returns the episode lines (also handed to
    `on_line` as each ends). `perception` is an `agent.perception.Perception`."""
    from escape_jax.agent.agent import Agent
    from escape_jax.agent.policy import PolicyConfig
    from escape_jax.sim.tasks import task_from_pddl

    if not specs:
        return []
    if batch < 1:
        raise UserError(f"--batch must be >= 1, got {batch}")
    sim_cfg = sim_cfg or perception.sim
    env = _env(sim_cfg)
    policy_cfg = policy_cfg or PolicyConfig(grid=perception.grid, cell=perception.cell)
    policy_cfg = dataclasses.replace(policy_cfg, aep=aep, horizon_min=sim_cfg.horizon_min,
                                     horizon_max=sim_cfg.horizon_max)
    # episodes of one floor plan run one after the other: its scene is built once
    first: dict[str, int] = {}
    for k, s in enumerate(specs):
        first.setdefault(s.floor_plan, k)
    specs = sorted(specs, key=lambda s: first[s.floor_plan])
    plans = subgoal_plans(specs, language, instructions, parser_dir)
    if expert is not None:
        expert.ensure(specs, env, quiet=progress is None)
    queue = list(zip(specs, plans))
    b = min(batch, len(queue))
    lanes: list[_Lane | None] = [None] * b
    lines: list[dict] = []

    def begin(i):
        spec, plan = queue.pop(0)
        st = spec.start()
        agent = Agent(perception, policy_cfg, seed)
        agent.start(plan["subgoals"], plan["task_type"], int(st.horizon),
                    episode_seed(seed, spec.id))
        task = task_from_pddl(spec.task_type, spec.pddl_params)
        lanes[i] = _Lane(spec, plan, agent, task, time.time())
        if video_dir is not None:
            from escape_jax.eval.video import EpisodeVideo
            lanes[i].video = EpisodeVideo(Path(video_dir) / f"{_safe(spec.id)}.mp4")
        return st

    starts = [begin(i) for i in range(b)]
    states = jax.tree.map(lambda *x: jnp.stack(x), *starts)
    frames = env.render_batch(states)
    pstate = perception.init(b)
    ok = np.ones(b, bool)
    size = sim_cfg.resolution
    stop_id = _action_id("Stop")
    least_px = policy_cfg.least_mask_px(size * size)
    final = _final_conditions(sim_cfg)
    fresh = False
    while any(lane is not None for lane in lanes):
        classes = np.full((b, 3), -1, np.int32)
        poses = np.zeros((b, 4), np.float32)
        for i, lane in enumerate(lanes):
            if lane is not None:
                lane.agent.observe(ok[i])
                classes[i] = lane.agent.wants()
                poses[i] = lane.agent.policy.pose_array()
        pstate, view = perception.step(pstate, frames, poses, ok, classes, states)
        _note_in_view(lanes, frames, least_px)
        actions = np.full(b, stop_id, np.int32)
        masks = np.zeros((b, size, size), bool)
        rgb = np.asarray(frames.rgb) if video_dir is not None else None
        for i, lane in enumerate(lanes):
            if lane is None:
                continue
            a, m = lane.agent.decide(view.lane(i))
            actions[i] = _action_id(a)
            if m is not None:
                masks[i] = m
            lane.actions.append(a)
            if lane.video is not None:
                lane.video.add(rgb[i], m, view.lane(i), lane.agent.policy)
        acted = _note_acting(lanes, states, frames, masks)
        states, frames, okd, errs = env.step_batch(states, frames, actions, masks)
        ok, done, errs = np.array(okd), np.asarray(states.done), np.asarray(errs)
        for i, lane in enumerate(lanes):
            if lane is None:
                continue
            lane.moved += int(lane.actions[-1] == "MoveAhead_25" and ok[i])
            if lane.acting and ok[i]:
                lane.acted += 1
                lane.acted_other += int(acted[i] not in lane.agent.policy.acted_on)
            elif lane.acting:
                name = ERROR_NAMES[int(errs[i])]
                lane.errors[name] = lane.errors.get(name, 0) + 1
                lane.failed_other += int(acted[i] not in lane.agent.policy.acted_on)
            if not done[i]:
                continue
            s, ts, t, fails = (int(v) for v in final(_lane(states, i), _lane(frames, i),
                                                      lane.task))
            line = _line(lane, s, ts, t, fails, sim_cfg, perception.name, language,
                         instructions, aep, seed, expert)
            if lane.video is not None:
                lane.video.close(line)
            lines.append(line)
            if on_line is not None:
                on_line(line)
            if progress is not None:
                progress(line)
            lanes[i] = None
            if queue:
                states = _set(states, i, begin(i))
                pstate = perception.reset(pstate, i)
                ok[i], fresh = True, True
        if fresh:                           # new episodes' first frames (one batched render)
            frames, fresh = env.render_batch(states), False
    return lines



def _note_in_view(lanes, frames, least_px: float) -> None:
    """For the failure analysis only (the agent never sees it): whether the true semantic
    image shows the current subgoal's target at least as large as the smallest mask the
    policy acts on, so that "object not found" splits into never in view and seen but not
    found in the map."""
    targets = np.full((len(lanes), 2), -1, np.int32)
    for i, lane in enumerate(lanes):
        if lane is not None:
            targets[i] = lane.agent.policy.targets()
    if not (targets >= 0).any():
        return
    counts = np.asarray(_target_pixels(frames.semantic, jnp.asarray(targets)))  # B ints
    for i, lane in enumerate(lanes):
        if lane is not None and (targets[i] >= 0).any() and counts[i] >= least_px:
            lane.in_view.add(lane.agent.policy.k)
            lane.in_view_steps += 1


def _note_acting(lanes, states, frames, masks) -> np.ndarray:
    """For the failure analysis only: which lanes interact with a mask this step, and the
    class of the object the simulator resolves each mask to (-1: none), so that a line can
    count the interactions that succeeded on an object the subgoal did not name."""
    for i, lane in enumerate(lanes):
        if lane is not None:
            lane.acting = bool(masks[i].any())
    if not any(lane is not None and lane.acting for lane in lanes):
        return np.full(len(lanes), -1)
    return np.asarray(_resolved_class(states, frames.instance, jnp.asarray(masks)))


@jax.jit
def _resolved_class(states, instance, masks):
    """i32[B]: the class of the object each lane's mask resolves to (ALFRED's rule), -1 none."""
    from escape_jax.sim.actions import resolve_mask

    class_of = jnp.asarray(cat.type_tables()["class_of"])

    def one(state, inst, mask):
        idx, found = resolve_mask(state, mask, inst)
        return jnp.where(found, class_of[state.scene.obj_type[idx]], -1)

    return jax.vmap(one)(states, instance, masks)


@jax.jit
def _target_pixels(semantic, targets):
    """i32[B]: the pixels of each lane's target classes (`targets` i32[B, 2], -1 for none),
    counted where the frames are, so that a step moves B integers to the host, not images."""
    t = targets[:, :, None, None]
    return jnp.sum(jnp.any((semantic[:, None] == t) & (t >= 0), 1), (1, 2))


def _line(lane: _Lane, s, ts, t, fails, sim_cfg, perception, language, instructions, aep,
          seed, expert) -> dict:
    spec, pol = lane.spec, lane.agent.policy
    if lane.actions[-1] == "Stop":
        ended = pol.ended_by or "stop"
    elif fails >= sim_cfg.max_fails:
        ended = "max_fails"
    else:
        ended = "max_steps"
    ours = expert.known.get(spec.task_id, {}) if expert is not None else {}
    k = min(pol.k, len(pol.seen) - 1)
    line = {
        "id": spec.id, "split": spec.split, "task_id": spec.task_id, "ann_index": spec.ann_index,
        "floor_plan": spec.floor_plan, "task_type": spec.task_type,
        "instructions": instructions, "language": language, "perception": perception,
        "oracle": perception == "oracle", "gt_masks": perception in ("oracle", "gt-masks"),
        "aep": aep, "seed": seed,
        "success": bool(s == ts), "goal_satisfied": s, "goal_total": ts, "steps": t,
        "path_length_m": round(lane.moved * sim_cfg.cell, 2),
        "expert_length": spec.expert_length or ours.get("length", 0),
        "expert_length_ours": ours.get("length"), "expert_success_ours": ours.get("success"),
        "parse_correct": lane.plan["parse_correct"], "parse": lane.plan["parse"],
        "parse_error": lane.plan["error"],
        "subgoals_done": pol.k, "subgoals_total": len(pol.subgoals), "ended_by": ended,
        "target_seen": bool(pol.seen[k]) if pol.seen else False,
        "target_in_view": k in lane.in_view, "target_in_view_steps": lane.in_view_steps,
        "target_best_prob": round(pol.best_prob, 3),
        "nav_failures": pol.stats["nav_failures"],
        "interaction_failures": pol.stats["interaction_failures"],
        "interactions_done": lane.acted, "interactions_other_class": lane.acted_other,
        "interaction_errors": dict(sorted(lane.errors.items())),
        "failed_interactions_other_class": lane.failed_other,
        "searches": pol.stats["searches"], "inspections": pol.stats["inspections"],
        "found_inspecting": pol.stats["found_inspecting"], "failures": fails,
        "trusted_plan_after": pol.stats.get("trusted_after"),
        "near_checks_after": pol.stats.get("near_checks_after"),
        "seconds": round(time.time() - lane.t0, 2),
        "actions": "".join(CODES[a] for a in lane.actions),
    }
    line["failure"] = failure_category(line)
    return line


def _action_id(name: str) -> int:
    from escape_jax.sim.actions import ACTION_ID
    return int(ACTION_ID[name])


def _safe(name: str) -> str:
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in name)


def _lane(tree, i):
    return jax.tree.map(lambda a: a[i], tree)


@jax.jit
def _set(tree, i, one):
    return jax.tree.map(lambda a, v: a.at[i].set(v), tree, one)


@functools.lru_cache(maxsize=4)
def _env(cfg):
    """One Env (its compiled step and renderer) per simulator config and process."""
    from escape_jax.sim.env import Env
    return Env(cfg)


@functools.lru_cache(maxsize=4)
def _final_conditions(cfg):
    from escape_jax.sim.tasks import goal_conditions, visible_objects

    @jax.jit
    def final(state, frame, task):
        s, ts = goal_conditions(state, task, visible_objects(state, frame.instance, cfg))
        return s, ts, state.t, state.fails

    return final


# -- metrics -------------------------------------------------------------------------------------------
def summarise(lines: Iterable[dict]) -> dict:
    """SR, GC, PLWSR, PLWGC and EF overall and per task type, and the failure breakdown."""
    from escape_jax.eval.metrics import EpisodeResult, aggregate_by_type

    lines = list(lines)
    results = [EpisodeResult(l["task_type"], l["success"], l["goal_satisfied"], l["goal_total"],
                             l["steps"], max(1, l["expert_length"])) for l in lines]
    out = aggregate_by_type(results)
    for m in out.values():
        m["ef"] = m["plwsr"] / m["sr"] if m["sr"] else 0.0
        m["ef_gc"] = m["plwgc"] / m["gc"] if m["gc"] else 0.0
    n = max(len(lines), 1)
    failures = {f: sum(l["failure"] == f for l in lines) / n for f in FAILURES}
    # object not found although the truth showed it: perception's miss, not exploration's
    in_view = (sum(l["failure"] == "object not found" and l["target_in_view"] for l in lines) / n
               if all("target_in_view" in l for l in lines) else None)
    # successful interactions on an object of a class the subgoal did not name: the masks'
    other = None
    if all("interactions_done" in l for l in lines):
        done = sum(l["interactions_done"] for l in lines)
        other = sum(l["interactions_other_class"] for l in lines) / done if done else 0.0
    # failed interactions by the simulator's error, and those whose mask was on another class
    errors = failed_other = None
    if all("interaction_errors" in l for l in lines):
        errors = {}
        for l in lines:
            for k, v in l["interaction_errors"].items():
                errors[k] = errors.get(k, 0) + v
        failed = sum(errors.values())
        failed_other = (sum(l["failed_interactions_other_class"] for l in lines) / failed
                        if failed else 0.0)
        errors = dict(sorted(errors.items()))
    return {"metrics": out, "failures": failures, "episodes": len(lines),
            "not_found_in_view": in_view, "interactions_other_class": other,
            "interaction_errors": errors, "failed_interactions_other_class": failed_other,
            "parse_accuracy": sum(l["parse_correct"] for l in lines) / n}


def metric_lines(summary: dict, config: dict) -> list[dict]:
    """The project's JSON lines: one per metric, overall and per task type."""
    base = {k: config.get(k) for k in ("split", "perception", "instructions", "language", "aep",
                                       "seed")}
    out = []
    for tt, m in summary["metrics"].items():
        extra = {} if tt == "all" else {"task_type": tt}
        for name in ("sr", "gc", "plwsr", "plwgc", "ef"):
            out.append({"name": name, "value": m[name], "unit": "fraction", **base,
                        "episodes": m["n"], **extra})
    for f, v in summary["failures"].items():
        out.append({"name": "failure", "kind": f, "value": v, "unit": "fraction of episodes",
                    **base, "episodes": summary["episodes"]})
    return out


def format_table(summary: dict) -> str:
    rows = [f"{'task type':36s} {'n':>5s} {'SR':>6s} {'GC':>6s} {'PLWSR':>6s} {'PLWGC':>6s} "
            f"{'EF':>5s}"]
    for tt, m in summary["metrics"].items():
        rows.append(f"{tt:36s} {m['n']:5d} {m['sr']:6.3f} {m['gc']:6.3f} {m['plwsr']:6.3f} "
                    f"{m['plwgc']:6.3f} {m['ef']:5.2f}")
    rows.append("failures: " + ", ".join(f"{k} {v:.3f}" for k, v in summary["failures"].items()))
    return "\n".join(rows)

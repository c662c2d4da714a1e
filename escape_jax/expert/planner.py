"""The full-knowledge expert: solves ALFRED's 7 task types from the simulator state.

It reads everything (state, scene, true instance masks) and acts closed-loop through the `Env`:
each subgoal navigates (BFS over poses, `nav.py`) to the cheapest pose from which its targets
are in view, found by geometry and confirmed with a render (`poses.py`), then issues ALFRED's
interaction sequence for that subgoal with the target's true mask (`subgoals.py`, which also
chains the subgoals of each task type). Instances are chosen greedily by estimated path cost.
Same state in, same actions out.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from escape_jax import categories as cat
from escape_jax.expert import nav as navlib
from escape_jax.expert.poses import ExpertError, PoseSearch
from escape_jax.expert.subgoals import TASKS, Subgoals
from escape_jax.sim.viewpoints import horizons

_TB = cat.type_tables()
WALK_HORIZON = 45           # ALFRED's expert moves looking 45 degrees down (89% of its steps)
CENTRE_WEIGHT = 1.0         # cost per 15 degrees between a pose's horizon and the target's
REACH = 1.0                 # metres from a target's centre the expert prefers to stand within
                            # (ALFRED's expert interacts at a median 0.8 m, 90% within 1.25 m)
NEAR_WEIGHT = 20.0          # cost per 0.25 m between a pose and the target: ALFRED's expert
                            # walks the shortest route (checked: its navigation between two
                            # interactions is BFS-shortest on our grids) to a viewpoint chosen
                            # per object, not per start; 20 was fitted on train (40 episodes,
                            # every 150th, ALFRED's instances: length ratio 0.77 at 0, 0.93 at
                            # 8, 0.95 at 20; `escape expert --split train --stride 150
                            # --limit 40 --near-weight W`)


@dataclasses.dataclass
class ExpertResult:
    """What `solve` did: the executed (action, mask or None) list and how it ended."""

    actions: list
    state: object
    success: bool
    goal: tuple[int, int]           # (satisfied, total) goal conditions at the end
    failures: int
    error: str = ""
    targets: tuple = ()             # the object slot each action aimed at (-1: none)

    @property
    def length(self) -> int:
        return len(self.actions)


@dataclasses.dataclass(frozen=True)
class Goal:
    """A task by type names (ALFRED's pddl_params, the object already '*Sliced' if sliced)."""

    task_type: str
    object_type: str
    parent_type: str = ""
    mrecep_type: str = ""
    toggle_type: str = ""
    sliced: bool = False

    @property
    def base_type(self) -> str:
        return self.object_type[: -len("Sliced")] if self.sliced else self.object_type


def as_goal(task) -> Goal:
    """Accept a taskgen.TaskSpec, a tasks.Task pytree, or a Goal."""
    if isinstance(task, Goal):
        return task
    if hasattr(task, "pddl_params"):
        return Goal(task.task_type, task.target_type, task.parent_target, task.mrecep_target,
                    task.toggle_target, task.object_sliced)
    name = lambda i: cat.SIM_TYPES[int(i)] if int(i) >= 0 else ""  # noqa: E731
    return Goal(cat.TASK_TYPES[int(task.task_type)], name(task.object_type),
                name(task.parent_type), name(task.mrecep_type), name(task.toggle_type),
                bool(task.sliced))


class _Expert(Subgoals, PoseSearch):
    """One solve: the state it acts on and what it did; ALFRED's subgoal sequences come from
    `Subgoals`, where it stands from `PoseSearch`."""

    def __init__(self, env, state, frame=None, reach=REACH, walk_horizon=WALK_HORIZON,
                 centre_weight=CENTRE_WEIGHT, prefer=frozenset(), near_weight=NEAR_WEIGHT):
        self.env, self.cfg = env, env.cfg
        self.near_weight = near_weight
        self.prefer = frozenset(int(o) for o in prefer)
        self.state = state
        self.frame = env.render(state) if frame is None else frame
        self.actions: list = []
        self.targets: list = []
        self.failures = 0
        sc = state.scene
        self.nav = np.asarray(sc.nav)
        self.cells = np.argwhere(self.nav)
        self.origin = np.asarray(sc.grid_origin, np.float64)
        self.xz = self.origin + self.cells * self.cfg.cell
        self.floor_y = float(sc.floor_y)
        self.types = np.asarray(sc.obj_type)
        self.half = np.asarray(sc.obj_half, np.float64)
        self.slice_of = np.asarray(sc.slice_of)
        self.basin_of = np.asarray(sc.basin_of)
        self.hs = horizons(self.cfg)
        self.reach = reach
        self.walk_horizon = walk_horizon
        self.centre_weight = centre_weight
        self.shell = [cat.TYPE_ID[t] for t in cat.SHELL_TYPES]
        self.min_px = max(1, int(round(10 * (self.cfg.resolution / 300) ** 2)))

    # -- state access ------------------------------------------------------------------------
    def arr(self, name):
        return np.asarray(getattr(self.state, name))

    def pose(self):
        ix, iz = np.round((self.arr("agent_xz") - self.origin) / self.cfg.cell).astype(int)
        return int(ix), int(iz), int(self.arr("yaw")) // 90 % 4, int(self.arr("horizon"))

    def box(self, state, o):
        pos = np.asarray(state.obj_pos[o], np.float64)
        h = self.half[o]
        return pos - h * [1, 0, 1], pos + h * [1, 2, 1]

    def instances(self, type_name):
        if not type_name:
            return []
        t = cat.TYPE_ID[type_name]
        return [int(i) for i in np.flatnonzero((self.types == t) & self.arr("obj_active"))
                if i != int(self.arr("held"))]

    def closed_ancestor(self, o, state=None):
        """The outermost closed openable that holds `o` (up to three levels), or -1."""
        st = self.state if state is None else state
        parent, is_open = np.asarray(st.obj_parent), np.asarray(st.obj_open)
        out, p = -1, int(parent[o])
        for _ in range(3):
            if p < 0:
                break
            if _TB["openable"][self.types[p]] and not is_open[p]:
                out = p
            p = int(parent[p])
        return out

    def with_open(self, c, flag=True):
        return self.state.replace(obj_open=self.state.obj_open.at[c].set(flag))

    # -- acting --------------------------------------------------------------------------------
    def step(self, action, obj=None):
        mask = None if obj is None else np.asarray(self.frame.instance) == obj
        if obj is not None and not mask.any():
            raise ExpertError(f"{action}: object {obj} ({cat.SIM_TYPES[self.types[obj]]}) "
                              f"is not in view")
        self.state, self.frame, info = self.env.step(self.state, self.frame, action, mask)
        self.actions.append((action, mask))
        self.targets.append(-1 if obj is None else int(obj))
        if not info.success:
            self.failures += 1
            if obj is not None:
                raise ExpertError(f"{action} on {cat.SIM_TYPES[self.types[obj]]} failed: "
                                  f"{info.error}")
        return info.success

    def visible_px(self, frame, o):
        return int(np.sum(np.asarray(frame.instance) == o))

    def near(self, state, o):
        """Within the simulator's interaction distance (its own rule, whatever it is)."""
        from escape_jax.sim.actions import object_distance
        d = float(object_distance(state, o, self.cfg.camera_height))
        return d <= self.cfg.visibility_distance

    def go(self, found):
        (ix, iz, k, hor), dist = found
        path = navlib.path_to(self.nav, dist, (ix, iz, k))
        if path and self.walk_horizon is not None:
            for a in navlib.look_actions(int(self.arr("horizon")), self.walk_horizon):
                self.step(a)
        for a in path:
            self.step(a)
        for a in navlib.look_actions(int(self.arr("horizon")), hor):
            self.step(a)

    def goto(self, reqs):
        """Walk to a pose that sees every requirement."""
        self.go(self.find_pose(reqs))

    def ensure_visible(self, o):
        if self.visible_px(self.frame, o) == 0 or not self.near(self.state, o):
            self.goto([(o, self.state)])


def solve(state, info, task, env, frame=None, *, reach: float = REACH,
          walk_horizon: int | None = WALK_HORIZON, centre_weight: float = CENTRE_WEIGHT,
          prefer=frozenset(), near_weight: float = NEAR_WEIGHT) -> ExpertResult:
    """Solve `task` from `state` with `env`; returns the executed actions and the outcome.

    Style knobs (defaults imitate ALFRED's expert, whose episodes set L*): `reach`, the
    preferred standing distance from targets (poses farther away are used only when no close
    one sees the target); `walk_horizon`, the horizon to walk at (None: walk at any);
    `centre_weight`, how much a horizon that centres the target is preferred. The shortest
    plans come from reach=1.5, walk_horizon=None, centre_weight=0, near_weight=0; `near_weight`,
    how much a pose near the target beats a short route to it. `prefer`: object slots to
    use when they serve (e.g. the instances ALFRED's own expert used, `run.alfred_instances`),
    before the cheapest other instance."""
    g = as_goal(task)
    ex = _Expert(env, state, frame, reach, walk_horizon, centre_weight, prefer, near_weight)
    error = ""
    try:
        if int(ex.arr("held")) >= 0:
            raise ExpertError("the expert starts with an empty hand")
        TASKS.get(g.task_type, TASKS["pick_and_place_simple"])(ex, g)
    except ExpertError as e:
        error = str(e)
    s, ts = _goal_reached(ex, task, g)
    return ExpertResult(ex.actions, ex.state, s == ts, (s, ts), ex.failures, error,
                        tuple(ex.targets))


def _goal_reached(ex, task, g: Goal) -> tuple[int, int]:
    """(satisfied, total) goal conditions of the task in the expert's last state and frame."""
    from escape_jax.sim.tasks import goal_conditions, task_from_pddl, visible_objects

    task_pt = task.to_task() if hasattr(task, "to_task") else (
        task if not isinstance(task, Goal) else None)
    if task_pt is None:
        task_pt = task_from_pddl(g.task_type, {
            "object_target": g.base_type, "parent_target": g.parent_type,
            "mrecep_target": g.mrecep_type, "toggle_target": g.toggle_type,
            "object_sliced": g.sliced})
    vis = visible_objects(ex.state, ex.frame.instance, ex.cfg)
    s, ts = goal_conditions(ex.state, task_pt, vis)
    return int(s), int(ts)

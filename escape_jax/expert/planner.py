"""The full-knowledge expert: solves ALFRED's 7 task types from the simulator state.

It reads everything (state, scene, true instance masks) and acts closed-loop through the `Env`:
each subgoal navigates (BFS over poses, `nav.py`) to the cheapest pose from which its targets
are in view, found by geometry (`viewpoints.pose_views`) and confirmed with a render, then
issues ALFRED's interaction sequence for that subgoal with the target's true mask:
  pickup           [Open container] Pickup [Close container]
  put              [Open receptacle] Put [Close receptacle]
  HeatObject       Open Microwave, Put, Close, ToggleOn, ToggleOff, Open, Pickup, Close
  CoolObject       Open Fridge, Put, Close, Open, Pickup, Close
  CleanObject      Put in SinkBasin, Faucet ToggleOn, ToggleOff, Pickup
  SliceObject      pick up a knife, Slice, put the knife down, pick up a slice
  look             pick up the object, go to the lamp, ToggleOn
Instances are chosen greedily by estimated path cost. Same state in, same actions out.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from escape_jax import categories as cat
from escape_jax.expert import nav as navlib
from escape_jax.sim.viewpoints import YAWS, horizons, pose_views

_TB = cat.type_tables()
RENDER_CHECKS = 24          # confirmed-by-render candidates tried per pose search


class ExpertError(RuntimeError):
    """The expert found no way to do a subgoal (an unreachable or invisible target)."""


@dataclasses.dataclass
class ExpertResult:
    """What `solve` did: the executed (action, mask or None) list and how it ended."""

    actions: list
    state: object
    success: bool
    goal: tuple[int, int]           # (satisfied, total) goal conditions at the end
    failures: int
    error: str = ""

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


class _Expert:
    def __init__(self, env, state, frame=None):
        self.env, self.cfg = env, env.cfg
        self.state = state
        self.frame = env.render(state) if frame is None else frame
        self.actions: list = []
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
        if not info.success:
            self.failures += 1
            if obj is not None:
                raise ExpertError(f"{action} on {cat.SIM_TYPES[self.types[obj]]} failed: "
                                  f"{info.error}")
        return info.success

    def visible_px(self, frame, o):
        return int(np.sum(np.asarray(frame.instance) == o))

    def near(self, state, o):
        xz = np.asarray(state.agent_xz, np.float64)
        cam = np.array([xz[0], self.floor_y + self.cfg.camera_height, xz[1]])
        lo, hi = self.box(state, o)
        return np.linalg.norm(cam - np.clip(cam, lo, hi)) <= self.cfg.visibility_distance

    # -- finding poses ---------------------------------------------------------------------------
    def find_pose(self, reqs):
        """Cheapest (ix, iz, r, horizon) from which every (object, state) in `reqs` is seen.

        Geometry ranks the poses; renders confirm them (occlusion), cheapest first.
        """
        ix, iz, r, h0 = self.pose()
        dist, prev = navlib.bfs(self.nav, (ix, iz, r))
        d = dist[self.cells[:, 0], self.cells[:, 1], :].astype(np.float64)     # [N,4]
        d[d < 0] = np.inf
        cost = d[:, :, None] + np.abs(self.hs - h0)[None, None, :] / 15.0       # [N,4,H]
        for margin, strict in ((0.85, True), (1.0, True), (1.0, False)):
            ok = np.ones(cost.shape, bool)
            for o, st in reqs:
                lo, hi = self.box(st, o)
                ok &= pose_views(self.xz, lo, hi, self.cfg, floor_y=self.floor_y, margin=margin)
            c = np.where(ok, cost, np.inf).ravel()
            order = np.argsort(c, kind="stable")
            for flat in order[:RENDER_CHECKS]:
                if not np.isfinite(c[flat]):
                    break
                n, k, hh = np.unravel_index(flat, cost.shape)
                if self._confirm(reqs, self.xz[n], int(YAWS[k]), int(self.hs[hh]), strict):
                    return (int(self.cells[n, 0]), int(self.cells[n, 1]), int(k),
                            int(self.hs[hh])), prev
        names = [cat.SIM_TYPES[self.types[o]] for o, _ in reqs]
        raise ExpertError(f"no reachable pose sees {names}")

    def _confirm(self, reqs, xz, yaw, hor, strict):
        import jax.numpy as jnp
        for o, st in reqs:
            s = st.replace(agent_xz=jnp.asarray(xz, jnp.float32), yaw=jnp.int32(yaw),
                           horizon=jnp.int32(hor))
            px = self.visible_px(self.env.render(s), o)
            if px < (self.min_px if strict else 1) or not self.near(s, o):
                return False
        return True

    def est_cost(self, o, state=None):
        """Cheap geometric estimate of the steps to see `o` (no render); inf if never."""
        st = self.state if state is None else state
        ix, iz, r, h0 = self.pose()
        dist, _ = navlib.bfs(self.nav, (ix, iz, r))
        d = dist[self.cells[:, 0], self.cells[:, 1], :].astype(np.float64)
        d[d < 0] = np.inf
        lo, hi = self.box(st, o)
        ok = pose_views(self.xz, lo, hi, self.cfg, floor_y=self.floor_y)
        cost = d[:, :, None] + np.abs(self.hs - h0)[None, None, :] / 15.0
        return float(np.min(np.where(ok, cost, np.inf)))

    def nearest(self, cands, state_fn=None):
        if not cands:
            raise ExpertError("no candidate instance")
        costs = [self.est_cost(o, state_fn(o) if state_fn else None) for o in cands]
        return cands[int(np.argmin(costs))]

    def goto(self, reqs):
        """Walk to a pose that sees every requirement."""
        (ix, iz, k, hor), prev = self.find_pose(reqs)
        for a in navlib.path_to(prev, (ix, iz, k)):
            self.step(a)
        for a in navlib.look_actions(int(self.arr("horizon")), hor):
            self.step(a)

    def ensure_visible(self, o):
        if self.visible_px(self.frame, o) == 0 or not self.near(self.state, o):
            self.goto([(o, self.state)])

    # -- subgoals ------------------------------------------------------------------------------
    def pickup(self, o):
        c = self.closed_ancestor(o)
        if c >= 0:
            self.goto([(c, self.state), (o, self.with_open(c))])
            self.step("OpenObject", c)
            self.ensure_visible(o)
            self.step("PickupObject", o)
            self.ensure_visible(c)
            self.step("CloseObject", c)
        else:
            self.goto([(o, self.state)])
            self.step("PickupObject", o)

    def put(self, r):
        openable = bool(_TB["openable"][self.types[r]])
        if openable and not bool(self.arr("obj_open")[r]):
            self.goto([(r, self.state), (r, self.with_open(r))])
            self.step("OpenObject", r)
            self.ensure_visible(r)
            self.step("PutObject", r)
            self.ensure_visible(r)
            self.step("CloseObject", r)
        else:
            self.goto([(r, self.state)])
            self.step("PutObject", r)

    def heat(self, o):
        m = self.nearest(self.instances("Microwave"))
        self.goto([(m, self.state), (m, self.with_open(m))])
        if not bool(self.arr("obj_open")[m]):
            self.step("OpenObject", m)
        self.ensure_visible(m)
        self.step("PutObject", m)
        self.step("CloseObject", m)
        if bool(self.arr("obj_on")[m]):
            self.step("ToggleObjectOff", m)
        self.step("ToggleObjectOn", m)
        self.step("ToggleObjectOff", m)
        self.step("OpenObject", m)
        self.ensure_visible(o)
        self.step("PickupObject", o)
        self.ensure_visible(m)
        self.step("CloseObject", m)

    def cool(self, o):
        f = self.nearest(self.instances("Fridge"))
        self.goto([(f, self.state), (f, self.with_open(f))])
        if not bool(self.arr("obj_open")[f]):
            self.step("OpenObject", f)
        self.ensure_visible(f)
        self.step("PutObject", f)
        self.step("CloseObject", f)
        self.step("OpenObject", f)
        self.ensure_visible(o)
        self.step("PickupObject", o)
        self.ensure_visible(f)
        self.step("CloseObject", f)

    def clean(self, o):
        basins = [int(self.basin_of[f]) for f in self.instances("Faucet") if self.basin_of[f] >= 0]
        basins = [b for b in basins if cat.SIM_TYPES[self.types[b]] == "SinkBasin"] or basins
        b = self.nearest(sorted(set(basins)))
        faucet = [f for f in self.instances("Faucet") if self.basin_of[f] == b][0]
        self.goto([(b, self.state), (faucet, self.state)])
        self.step("PutObject", b)
        self.ensure_visible(faucet)
        if bool(self.arr("obj_on")[faucet]):
            self.step("ToggleObjectOff", faucet)
        self.step("ToggleObjectOn", faucet)
        self.step("ToggleObjectOff", faucet)
        self.ensure_visible(o)
        self.step("PickupObject", o)

    def slice_and_pick(self, whole):
        """Pick a knife, slice `whole`, put the knife down, pick up one slice; returns it."""
        knives = self.instances("Knife") + self.instances("ButterKnife")
        k = self.nearest(knives)
        self.pickup(k)
        c = self.closed_ancestor(whole)
        if c >= 0:
            self.goto([(c, self.state), (whole, self.with_open(c))])
            self.step("OpenObject", c)
            self.ensure_visible(whole)
        else:
            self.goto([(whole, self.state)])
        self.step("SliceObject", whole)
        self.put(self._knife_spot(k))
        slices = [int(s) for s in np.flatnonzero(self.slice_of == whole)
                  if bool(self.arr("obj_active")[s])]
        px = [self.visible_px(self.frame, s) for s in slices]
        piece = slices[int(np.argmax(px))] if max(px, default=0) > 0 else slices[0]
        self.pickup(piece)
        return piece

    def _knife_spot(self, knife):
        """A receptacle to leave the knife on: one in view if possible, else the nearest."""
        kt = self.types[knife]
        ok = [int(i) for i in np.flatnonzero(_TB["can_contain"][self.types, kt]
                                             & self.arr("obj_active"))
              if not _TB["pickupable"][self.types[i]]
              and (not _TB["openable"][self.types[i]] or bool(self.arr("obj_open")[i]))]
        if not ok:
            raise ExpertError("nowhere to put the knife down")
        seen = [r for r in ok if self.visible_px(self.frame, r) > 0 and self.near(self.state, r)]
        return max(seen, key=lambda r: self.visible_px(self.frame, r)) if seen else self.nearest(ok)

    def target(self, g: Goal, exclude=()):
        """Pick up (slicing first if needed) one instance of the task's object; return it."""
        if g.sliced:
            wholes = [o for o in self.instances(g.base_type) if not self.arr("obj_sliced")[o]]
            ready = [o for o in self.instances(g.object_type) if o not in exclude]
            if ready and not wholes:
                o = self.nearest(ready)
                self.pickup(o)
                return o
            return self.slice_and_pick(self.nearest(wholes))
        o = self.nearest([o for o in self.instances(g.object_type) if o not in exclude])
        self.pickup(o)
        return o

    def parent_for(self, g: Goal, kind=None):
        cands = self.instances(g.parent_type)
        if kind is not None:
            cands = [r for r in cands if _TB["can_contain"][self.types[r], kind]]
        return self.nearest(cands)


def solve(state, info, task, env, frame=None) -> ExpertResult:
    """Solve `task` from `state` with `env`; returns the executed actions and the outcome."""
    from escape_jax.sim.tasks import goal_conditions, visible_objects

    g = as_goal(task)
    ex = _Expert(env, state, frame)
    error = ""
    try:
        t = g.task_type
        held = int(ex.arr("held"))
        if held >= 0:
            raise ExpertError("the expert starts with an empty hand")
        if t == "look_at_obj_in_light":
            ex.target(g)
            lamp = ex.nearest(ex.instances(g.toggle_type))
            ex.goto([(lamp, ex.state)])
            if not bool(ex.arr("obj_on")[lamp]):
                ex.step("ToggleObjectOn", lamp)
        elif t == "pick_two_obj_and_place":
            first = ex.target(g)
            r = ex.parent_for(g, ex.types[first])
            ex.put(r)
            ex.target(g, exclude=(first,))
            ex.put(r)
        elif t == "pick_and_place_with_movable_recep":
            o = ex.target(g)
            m = ex.nearest([m for m in ex.instances(g.mrecep_type)
                            if _TB["can_contain"][ex.types[m], ex.types[o]]])
            ex.put(m)
            ex.pickup(m)
            ex.put(ex.parent_for(g, ex.types[m]))
        else:
            o = ex.target(g)
            if t == "pick_heat_then_place_in_recep":
                ex.heat(o)
            elif t == "pick_cool_then_place_in_recep":
                ex.cool(o)
            elif t == "pick_clean_then_place_in_recep":
                ex.clean(o)
            ex.put(ex.parent_for(g, ex.types[o]))
    except ExpertError as e:
        error = str(e)
    task_pt = task.to_task() if hasattr(task, "to_task") else (
        task if not isinstance(task, Goal) else None)
    if task_pt is None:
        from escape_jax.sim.tasks import task_from_pddl
        task_pt = task_from_pddl(g.task_type, {
            "object_target": g.base_type, "parent_target": g.parent_type,
            "mrecep_target": g.mrecep_type, "toggle_target": g.toggle_type,
            "object_sliced": g.sliced})
    vis = visible_objects(ex.state, ex.frame.instance, ex.cfg)
    s, ts = goal_conditions(ex.state, task_pt, vis)
    s, ts = int(s), int(ts)
    return ExpertResult(ex.actions, ex.state, s == ts, (s, ts), ex.failures, error)

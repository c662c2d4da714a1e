"""Procedural houses: seeded kitchens, living rooms, bedrooms and bathrooms (`SceneBuilder`).

One call draws a rectangular room (sometimes L-shaped: a walled-off corner), places the room
type's furniture modules (`rooms.py`) along the walls and in the middle, derives the navigable
floor (0.25 m cells clear of furniture, the largest connected part), and puts small objects on
or in compatible receptacles. A layout is kept only if every receptacle, openable, lamp and
small object can be seen from some reachable pose (geometry, `viewpoints.pose_views`);
otherwise the next attempt of the same seed is drawn, so a seed always gives the same scene.
`generate_episode` adds a task (`taskgen`) and the episode's start state.
"""

from __future__ import annotations

import dataclasses
from collections import deque

import jax.numpy as jnp
import numpy as np

from escape_jax import categories as cat
from escape_jax.config import CELL, SimConfig
from escape_jax.sim import rooms
from escape_jax.sim.builder import SceneBuilder, SceneInfo, add_openable
from escape_jax.sim.state import OPEN_ONLY, Scene, WorldState, initial_state
from escape_jax.sim.viewpoints import pose_views

WALL_H = 2.6
AGENT_RADIUS = 0.2        # a cell is blocked when furniture comes closer than this
BLOCK_BELOW = 1.3         # only volumes starting below this height block walking
MAX_ATTEMPTS = 40         # layouts tried per scene
TASK_ATTEMPTS = 8         # tasks tried per episode
LOW_INSIDE = 0.3          # openable interiors below this height hold no task objects
_TB = cat.type_tables()


class GenerationError(RuntimeError):
    """No valid layout for this (room type, seed, requirements) within MAX_ATTEMPTS."""


class _Retry(Exception):
    pass


@dataclasses.dataclass
class _Vol:
    x0: float
    x1: float
    z0: float
    z1: float
    y0: float
    y1: float

    def hits(self, o: "_Vol", gap: float) -> bool:
        return (self.x0 < o.x1 + gap and o.x0 < self.x1 + gap and self.z0 < o.z1 + gap
                and o.z0 < self.z1 + gap and self.y0 < o.y1 and o.y0 < self.y1)


def _check_room(room_type: str) -> rooms.RoomSpec:
    if room_type not in rooms.ROOMS:
        raise ValueError(f"unknown room type {room_type!r}; known: {rooms.ROOM_TYPES}")
    return rooms.ROOMS[room_type]


def generate_scene(room_type: str, seed: int, cfg: SimConfig, *, require: tuple[str, ...] = (),
                   require_furniture: tuple[str, ...] = (),
                   avoid_parent: dict | None = None) -> tuple[Scene, SceneInfo]:
    """A procedural room. `require` lists small object types that must be present (repeat a
    type for several instances), `require_furniture` receptacle/appliance types that must be,
    and `avoid_parent` {small type: receptacle types} where a required object may not start.

    `info.extra` holds `parent` (initial receptacle of each object slot, -1 none), `room_size`,
    `attempt`, `required` (slot indices of the required small objects, in `require` order).
    """
    spec = _check_room(room_type)
    for t in require:
        if t not in rooms.SIZES or t not in cat.PICKUPABLE:
            raise ValueError(f"required object {t!r} is not a small pickupable type with a size")
    for t in require_furniture:
        if not rooms.modules_providing(room_type, t):
            raise ValueError(f"no {room_type} module provides {t!r}; "
                             f"available: {sorted(rooms.provided_types(room_type))}")
    for attempt in range(MAX_ATTEMPTS):
        rng = np.random.default_rng([int(seed), attempt, rooms.ROOM_TYPES.index(room_type)])
        try:
            return _attempt(room_type, spec, seed, attempt, rng, cfg, tuple(require),
                            tuple(require_furniture), avoid_parent or {})
        except _Retry:
            continue
    raise GenerationError(f"no valid {room_type} layout for seed {seed} with require={require}, "
                          f"require_furniture={require_furniture} in {MAX_ATTEMPTS} attempts")


def _attempt(room_type, spec, seed, attempt, rng, cfg, require, require_furniture, avoid):
    max_side = (cfg.grid_size - 4) * CELL
    lo_s, hi_s = spec.size
    hi_s = min(hi_s, max_side)
    w = float(np.round(rng.uniform(lo_s, hi_s) / CELL) * CELL)
    d = float(np.round(rng.uniform(lo_s, hi_s) / CELL) * CELL)
    sb = SceneBuilder(f"{room_type}_{seed}", seed=attempt, room_type=room_type)
    vols: list[_Vol] = []
    blocking: list[_Vol] = []
    _shell(sb, w, d, rng, spec, vols, blocking)

    placed = _place_modules(room_type, spec, w, d, rng, vols, blocking, require_furniture)
    made: list[rooms.Recep] = []
    for mod, slot in placed:
        mod.build(sb, slot, rng, made, **dict(mod.kw))

    cells = _navigable(w, d, blocking)
    if len(cells) < 12:
        raise _Retry
    xz = np.array(cells, np.float64) * CELL
    occ = _Occluders(sb)
    # every interactable piece of furniture must be seen from somewhere, unoccluded
    for i, o in enumerate(sb.objs):
        t = cat.TYPE_ID[o.type_name]
        if _TB["receptacle"][t] or _TB["openable"][t] or _TB["toggleable"][t]:
            lo, hi = o.pos0 - o.half * [1, 0, 1], o.pos0 + o.half * [1, 2, 1]
            if not pose_views(xz, lo, hi, cfg, occluders=occ.without(i)).any():
                raise _Retry
    parents, required_idx = _place_small(sb, room_type, spec, rng, made, xz, cfg, require, avoid,
                                         occ)
    sb.nav = set(cells)
    scene, info = sb.build(cfg)
    info.extra.update(parent=parents + [-1] * (cfg.max_objects - len(parents)), room_size=(w, d),
                      attempt=attempt, seed=int(seed), required=required_idx)
    return scene, info


class _Occluders:
    """The furniture's closed-state boxes, for line-of-sight tests (shell boxes left out)."""

    def __init__(self, sb):
        keep = [b for b in sb.boxes if b[3] != OPEN_ONLY
                and sb.objs[b[2]].type_name not in ("Floor", "Ceiling")]
        self.lo = np.array([b[0] for b in keep], np.float64).reshape(-1, 3)
        self.hi = np.array([b[1] for b in keep], np.float64).reshape(-1, 3)
        self.owner = np.array([b[2] for b in keep], np.int64)

    def without(self, *objs):
        m = ~np.isin(self.owner, objs)
        return self.lo[m], self.hi[m]


def _shell(sb, w, d, rng, spec, vols, blocking):
    t = 0.1
    sb.add_block("Floor", [-t, -0.02, -t], [w + t, 0.0, d + t])
    sb.add_block("Ceiling", [-t, WALL_H, -t], [w + t, WALL_H + 0.02, d + t])
    wall = sb.add_object("Wall", [-t, 0.0, -t], [w + t, WALL_H, d + t])
    for lo, hi in (([-t, 0, -t], [0, WALL_H, d + t]), ([w, 0, -t], [w + t, WALL_H, d + t]),
                   ([0, 0, -t], [w, WALL_H, 0]), ([0, 0, d], [w, WALL_H, d + t])):
        sb.add_box(wall, lo, hi)
    if rng.random() < spec.l_shape:
        nw = float(np.round(rng.uniform(0.75, min(1.5, w / 3)) / CELL) * CELL)
        nd = float(np.round(rng.uniform(0.75, min(1.5, d / 3)) / CELL) * CELL)
        cx, cz = rng.integers(2), rng.integers(2)
        x0, z0 = (0.0 if cx == 0 else w - nw), (0.0 if cz == 0 else d - nd)
        sb.add_box(wall, [x0, 0, z0], [x0 + nw, WALL_H, z0 + nd], shade=0.95)
        v = _Vol(x0, x0 + nw, z0, z0 + nd, 0.0, WALL_H)
        vols.append(v)
        blocking.append(v)


def _wall_len(wall, w, d):
    return w if wall in (0, 2) else d


def _vol(slot: rooms.Slot, mod: rooms.Module) -> _Vol:
    x0, x1, z0, z1 = slot.footprint()
    return _Vol(x0, x1, z0, z1, mod.bottom, mod.height)


def _place_modules(room_type, spec, w, d, rng, vols, blocking, require_furniture):
    counts = {name: int(rng.integers(mn, mx + 1)) for name, mn, mx in spec.modules}
    required = {name for name, mn, _ in spec.modules if mn > 0}
    for t in require_furniture:
        names = rooms.modules_providing(room_type, t)
        if not any(counts[n] > 0 for n in names):
            pick = names[int(rng.integers(len(names)))]
            counts[pick] = max(1, counts[pick])
        required.update(n for n in names if counts[n] > 0)
    order = [n for n, _, _ in spec.modules for _ in range(counts[n])]
    placed = []

    def add(mod, slot, gap=0.0):
        v = _vol(slot, mod)
        if v.x0 < -1e-6 or v.z0 < -1e-6 or v.x1 > w + 1e-6 or v.z1 > d + 1e-6:
            return False
        if any(v.hits(o, gap) for o in vols):
            return False
        vols.append(v)
        if mod.place != "mount" and v.y0 < BLOCK_BELOW:
            blocking.append(v)
        placed.append((mod, slot))
        return True

    # kitchen counter runs: contiguous along walls, the fridge at an end
    run = [n for n in order if rooms.MODULES[n].place == "run"]
    if run:
        rng.shuffle(run)
        if "fridge" in run:
            run.remove("fridge")
            run.insert(0 if rng.random() < 0.5 else len(run), "fridge")
        start = int(rng.integers(4))
        walls = [(start + k) % 4 for k in range(4)]
        pending = list(run)
        for wall in walls:
            length = _wall_len(wall, w, d)
            u = 0.0
            while pending:
                mod = rooms.MODULES[pending[0]]
                width = float(np.round(rng.uniform(*mod.width) / 0.05) * 0.05)
                ok = False
                while u + width <= length + 1e-6:
                    if add(mod, rooms.Slot(wall, u, width, mod.depth, (w, d))):
                        ok = True
                        break
                    u += 0.05
                if not ok:
                    break
                u += width
                pending.pop(0)
        if any(n in required for n in pending):
            raise _Retry
    for name in order:
        mod = rooms.MODULES[name]
        if mod.place == "run":
            continue
        ok = False
        for _ in range(40):
            width = float(np.round(rng.uniform(*mod.width) / 0.05) * 0.05)
            wall = int(rng.integers(4))
            length = _wall_len(wall, w, d)
            if mod.place == "free":
                other = d if wall in (0, 2) else w
                lo_v, hi_v = 0.9, other - mod.depth - 0.9
                lo_u, hi_u = 0.7, length - width - 0.7
                if hi_v < lo_v or hi_u < lo_u:
                    break
                slot = rooms.Slot(wall, float(np.round(rng.uniform(lo_u, hi_u) / 0.05) * 0.05),
                                  width, mod.depth, (w, d),
                                  v0=float(np.round(rng.uniform(lo_v, hi_v) / 0.05) * 0.05))
                ok = add(mod, slot, gap=0.55)
            else:
                if length - width < 0:
                    continue
                u = float(np.round(rng.uniform(0, length - width) / 0.05) * 0.05)
                ok = add(mod, rooms.Slot(wall, u, width, mod.depth, (w, d)), gap=0.05)
            if ok:
                break
        if not ok and name in required:
            raise _Retry
    return placed


def _navigable(w, d, blocking) -> list[tuple[int, int]]:
    """The largest 4-connected set of cell centres AGENT_RADIUS clear of furniture and walls."""
    nx, nz = int(round(w / CELL)), int(round(d / CELL))
    free = set()
    for gx in range(1, nx):
        for gz in range(1, nz):
            x, z = gx * CELL, gz * CELL
            if all(max(v.x0 - x, 0, x - v.x1) ** 2 + max(v.z0 - z, 0, z - v.z1) ** 2
                   >= (AGENT_RADIUS - 1e-6) ** 2 for v in blocking):
                free.add((gx, gz))
    best: list = []
    seen = set()
    for c in sorted(free):
        if c in seen:
            continue
        comp = _component(c, free)
        seen |= comp
        if len(comp) > len(best):
            best = sorted(comp)
    if len(best) < 0.6 * len(free):
        raise _Retry
    return best


def _component(start, cells) -> set:
    out, todo = {start}, deque([start])
    while todo:
        x, z = todo.popleft()
        for n in ((x + 1, z), (x - 1, z), (x, z + 1), (x, z - 1)):
            if n in cells and n not in out:
                out.add(n)
                todo.append(n)
    return out


def connected(cells) -> bool:
    """True when the cells form one 4-connected set."""
    cells = set(map(tuple, cells))
    return bool(cells) and len(_component(next(iter(sorted(cells))), cells)) == len(cells)


def _cost(type_name, cfg):
    n = 1 + (cfg.slices_per_object if type_name in cat.SLICE_OF else 0)
    return n, n + (1 if type_name == "Box" else 0)


def _place_small(sb, room_type, spec, rng, made, xz, cfg, require, avoid, occ):
    """Put the required then optional small objects on reachable compatible receptacles."""
    pool = rooms.SMALL_POOL[room_type]
    n_opt = int(rng.integers(spec.n_small[0], spec.n_small[1] + 1))
    wanted = [(t, True) for t in require] + [(pool[int(rng.integers(len(pool)))], False)
                                             for _ in range(n_opt)]
    objs_left = cfg.max_objects - len(sb.objs)
    boxes_left = cfg.max_boxes - len(sb.boxes)
    occupied: dict[int, list] = {}
    placed = []       # (type, lo, hi, parent, required)
    counts: dict[str, int] = {}
    for t, req in wanted:
        no, nb = _cost(t, cfg)
        if no > objs_left or nb > boxes_left or (not req and counts.get(t, 0) >= 3):
            if req:
                raise _Retry
            continue
        spot = _find_spot(sb, t, made, rng, occupied, xz, cfg,
                          avoid.get(t, ()) if req else (), req, occ)
        if spot is None:
            if req:
                raise _Retry
            continue
        placed.append((t, *spot, req))
        objs_left -= no
        boxes_left -= nb
        counts[t] = counts.get(t, 0) + 1
    parents = [-1] * len(sb.objs)
    required_idx = []
    for t, lo, hi, parent, req in placed:
        if t == "Box":
            idx = add_openable(sb, "Box", lo, hi, 3)
        else:
            idx = sb.add_block(t, lo, hi)
        parents.append(parent)
        if req:
            required_idx.append(idx)
        if t in cat.SLICE_OF:
            parents += [-1] * len(sb.add_slices(idx, cfg.slices_per_object))
    return parents, required_idx


def _find_spot(sb, t, made, rng, occupied, xz, cfg, avoid, required, occ):
    sx, sy, sz = rooms.SIZES[t]
    tid = cat.TYPE_ID[t]
    cands = [r for r in made if _TB["can_contain"][cat.TYPE_ID[sb.objs[r.idx].type_name], tid]
             and sb.objs[r.idx].type_name not in avoid and r.clearance >= sy]
    if required:
        # drawers only show their front strip, and floor-level cupboards are at the edge of
        # the camera's 1.5 m reach: keep task objects out of both
        keep = [r for r in cands if sb.objs[r.idx].type_name != "Drawer"
                and not (r.front is not None and sb.objs[r.idx].surf_lo[1] < LOW_INSIDE)]
        cands = keep or cands
    order = rng.permutation(len(cands))
    for k in order:
        r = cands[k]
        o = sb.objs[r.idx]
        lo, hi = o.surf_lo.astype(np.float64), o.surf_hi.astype(np.float64)
        if r.front is not None:       # stay in the half behind the open front
            axis, pos = r.front // 2, r.front % 2 == 1
            mid = (lo[axis] + hi[axis]) / 2
            if pos:
                lo[axis] = mid
            else:
                hi[axis] = mid
        for _ in range(8):
            wx, wz = (sx, sz) if rng.random() < 0.5 else (sz, sx)
            if hi[0] - lo[0] < wx + 0.02 or hi[2] - lo[2] < wz + 0.02:
                wx, wz = sz, sx
                if hi[0] - lo[0] < wx + 0.02 or hi[2] - lo[2] < wz + 0.02:
                    break
            x = rng.uniform(lo[0] + 0.01, hi[0] - wx - 0.01)
            z = rng.uniform(lo[2] + 0.01, hi[2] - wz - 0.01)
            rect = (x, x + wx, z, z + wz)
            if any(rect[0] < q[1] + 0.02 and q[0] < rect[1] + 0.02 and rect[2] < q[3] + 0.02
                   and q[2] < rect[3] + 0.02 for q in occupied.get(r.idx, ())):
                continue
            y = float(lo[1]) + 0.002
            blo = np.array([x, y, z], np.float32)
            bhi = np.array([x + wx, y + sy, z + wz], np.float32)
            if not pose_views(xz, blo, bhi, cfg, occluders=occ.without(r.idx)).any():
                continue
            occupied.setdefault(r.idx, []).append(rect)
            return blo, bhi, r.idx
    return None


# -- episodes --------------------------------------------------------------------------------

def episode_state(scene: Scene, info: SceneInfo, rng: np.random.Generator,
                  *, dirty: tuple[int, ...] = ()) -> WorldState:
    """The start state: initial parents, lamps off, a random navigable pose (yaw a multiple of
    90, horizon 30), and the listed objects dirty."""
    nav = np.argwhere(np.asarray(scene.nav))
    gx, gz = nav[int(rng.integers(len(nav)))]
    xz = np.asarray(scene.grid_origin) + np.array([gx, gz], np.float32) * CELL
    yaw = int(rng.integers(4)) * 90
    state = initial_state(scene, xz.astype(np.float32), yaw, 30)
    parent = np.asarray(info.extra["parent"], np.int32)
    dirty_arr = np.zeros(parent.shape[0], bool)
    dirty_arr[list(dirty)] = True
    return state.replace(obj_parent=jnp.asarray(parent), obj_dirty=jnp.asarray(dirty_arr))


def generate_episode(room_type: str, seed: int, cfg: SimConfig, *, task_type: str | None = None):
    """(start WorldState, SceneInfo, TaskSpec): a task sampled for the room type, a room that
    holds everything the task needs (reachable), and its start state. Same seed, same episode."""
    from escape_jax.sim import taskgen

    _check_room(room_type)
    rng = np.random.default_rng([int(seed), 7919, rooms.ROOM_TYPES.index(room_type)])
    for _ in range(TASK_ATTEMPTS):     # a task whose objects fit nowhere is drawn again
        spec = taskgen.sample_task(room_type, rng, task_type=task_type)
        try:
            scene, info = generate_scene(room_type, seed, cfg, require=spec.require,
                                         require_furniture=spec.require_furniture,
                                         avoid_parent=spec.avoid_parent)
            break
        except GenerationError:
            continue
    else:
        raise GenerationError(f"no {room_type} episode for seed {seed} in {TASK_ATTEMPTS} tasks")
    taskgen.check_task(spec, info)
    info.extra["goal"] = spec.goal
    dirty = ()
    if spec.task_type == "pick_clean_then_place_in_recep":
        want = cat.TYPE_ID[spec.object_target]
        dirty = tuple(i for i, t in enumerate(np.asarray(scene.obj_type)[: len(info.types)])
                      if info.types[i] and t == want)
    state = episode_state(scene, info, rng, dirty=dirty)
    return state, info, spec

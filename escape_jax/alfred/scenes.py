"""ALFRED floor plans as box-world scenes, rebuilt from the released metadata alone.

What a floor plan gives (see docs/alfred_scenes.md for the full recipe):
  * the navigable cells: the layout's reachable points plus every cell the experts stood on
    (the released layouts miss about one cell in eight of those);
  * the fixed objects (furniture, appliances, fixtures): every non-pickupable objectId named by
    the trajectories' plans and actions, and every key of FloorPlanN-openable.json. The objectId
    position is the asset's pivot; the box around it (size and offset) is fitted to the experts'
    recorded 2D boxes of that instance (`sizes.fit_boxes`), regularised towards the per-type
    table, then cut back so it does not cover a navigable cell, and grown so its surface holds
    the objects the episodes put on or in it;
  * the movable objects: per episode, from `scene.object_poses` (see `episode.py`); their boxes
    are fitted per asset (objectName) the same way;
  * walls along the boundary of the room region (navigable cells grown by one cell, plus the
    furniture and object footprints), a floor and a ceiling;
  * every other type of FloorPlanN-objects.json, placed where nothing else is.

`build_scene` returns the floor plan's fixed part as a `Scene` plus a `SceneInfo` whose
`extra["plan"]` (a `PlanModel`) lets `episode.episode_scene` add an episode's objects.
"""

from __future__ import annotations

import dataclasses
import json
from collections import Counter, defaultdict
from pathlib import Path

import numpy as np

from escape_jax import categories as cat
from escape_jax.alfred import sizes
from escape_jax.alfred.data import load_layout, read_json, room_type
from escape_jax.config import CAMERA_HEIGHT, CELL, SimConfig, with_overrides
from escape_jax.errors import UserError
from escape_jax.sim.builder import SceneBuilder, add_openable
from escape_jax.sim.state import MAX_SHELVES

NAV_MARGIN = 0.15        # furniture keeps this far from the centre of a navigable cell
WALL_THICK = 0.1
MIN_CEILING = 2.6
# Types the episodes move (object_poses) beyond ALFRED's receptacle-content list.
EXTRA_MOVABLE = frozenset({"PaperTowelRoll", "ScrubBrush", "TeddyBear", "Boots"})
MOVABLE = cat.PICKUPABLE | EXTRA_MOVABLE
# Receptacles whose shelves are read off the episodes' things standing inside them.
SHELVED = frozenset({"Fridge", "Microwave"})
# Receptacles whose contents sit below their rim (tested with an inside test, not a top test).
BINS = frozenset({"GarbageCan", "LaundryHamper", "Bowl", "Pot",
                  "Pan", "Cup", "Mug", "Box"}) | cat.OPENABLE
# Hand-set sizes for types the data never shows up close: (half extents along the wall,
# vertical, depth), height of the bottom above the floor, whether it hangs on a wall.
PLACED = {
    "Window": ((0.6, 0.5, 0.03), 0.9, True), "Painting": ((0.35, 0.3, 0.02), 1.3, True),
    "Poster": ((0.25, 0.35, 0.01), 1.3, True), "Mirror": ((0.3, 0.4, 0.02), 1.0, True),
    "LightSwitch": ((0.04, 0.06, 0.01), 1.2, True), "Blinds": ((0.6, 0.6, 0.02), 1.0, True),
    "Curtains": ((0.7, 1.1, 0.04), 0.3, True), "ShowerHead": ((0.05, 0.05, 0.1), 1.9, True),
    "TowelHolder": ((0.25, 0.03, 0.05), 1.2, True), "HandTowelHolder": ((0.1, 0.03, 0.05), 1.2, True),
    "ToiletPaperHanger": ((0.08, 0.03, 0.05), 0.7, True), "PaintingHanger": ((0.1, 0.02, 0.02), 1.5, True),
    "Chair": ((0.22, 0.45, 0.22), 0.0, False), "HousePlant": ((0.15, 0.3, 0.15), 0.0, False),
    "StoveKnob": ((0.02, 0.02, 0.02), 0.9, True), "Television": ((0.5, 0.3, 0.05), 0.9, True),
    "ShowerCurtain": ((0.6, 0.9, 0.02), 0.2, False), "ShowerDoor": ((0.5, 0.9, 0.02), 0.0, False),
    "ShowerGlass": ((0.5, 0.9, 0.02), 0.0, False), "Bathtub": ((0.8, 0.3, 0.4), 0.0, False),
    "Lamp": ((0.15, 0.4, 0.15), 0.0, False), "Footstool": ((0.2, 0.15, 0.2), 0.0, False),
    "LaundryHamperLid": ((0.2, 0.02, 0.2), 0.6, False), "TVStand": ((0.6, 0.25, 0.25), 0.0, False),
}
# Surfaces an object can rest on, checked top-down: (vertical tolerance below, above).
_TOP_TOL = (0.07, 0.25)


def alfred_config(cfg: SimConfig | None = None) -> SimConfig:
    """ALFRED scenes need more slots than the generic preset: the largest kitchen episode holds
    about 66 movable objects, 52 fixtures, slices, walls and the placed types."""
    cfg = cfg or SimConfig.default()
    return with_overrides(cfg, max_objects=max(cfg.max_objects, 192),
                          max_boxes=max(cfg.max_boxes, 384), grid_size=max(cfg.grid_size, 80))


@dataclasses.dataclass
class Fixture:
    """One fixed object: world box, placement region, and which face looks into the room."""

    object_id: str
    type: str
    lo: np.ndarray
    hi: np.ndarray
    front: int                       # face index (0 -x, 1 +x, 4 -z, 5 +z) facing the agent
    surf_lo: np.ndarray | None = None
    surf_hi: np.ndarray | None = None
    source: str = "fit"              # fit | prior | placed
    holes: list = dataclasses.field(default_factory=list)   # (lo, hi) footprints cut out
    shelves: list = dataclasses.field(default_factory=list)  # shelf heights inside (a fridge's)

    def to_json(self) -> dict:
        d = {"object_id": self.object_id, "type": self.type, "front": self.front, "source": self.source,
             "lo": _r(self.lo), "hi": _r(self.hi), "holes": [[_r(a), _r(b)] for a, b in self.holes],
             "shelves": [round(float(y), 4) for y in self.shelves]}
        if self.surf_lo is not None:
            d["surf_lo"], d["surf_hi"] = _r(self.surf_lo), _r(self.surf_hi)
        return d

    @classmethod
    def from_json(cls, d: dict) -> "Fixture":
        a = lambda k: None if k not in d else np.asarray(d[k], np.float32)  # noqa: E731
        return cls(d["object_id"], d["type"], a("lo"), a("hi"), d["front"], a("surf_lo"),
                   a("surf_hi"), d.get("source", "fit"),
                   [(np.asarray(x, np.float32), np.asarray(y, np.float32)) for x, y in d.get("holes", [])],
                   [float(y) for y in d.get("shelves", [])])

    def boxes(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """The fixture's box minus the footprints of its holes (each split into <= 4 boxes)."""
        out = [(self.lo.copy(), self.hi.copy())]
        for hlo, hhi in self.holes:
            nxt = []
            for lo, hi in out:
                if np.any(hhi[[0, 2]] <= lo[[0, 2]]) or np.any(hlo[[0, 2]] >= hi[[0, 2]]):
                    nxt.append((lo, hi))
                    continue
                x0, x1 = max(lo[0], hlo[0]), min(hi[0], hhi[0])
                for a, b in ((lo[0], x0), (x1, hi[0])):          # left and right strips
                    if b - a > 1e-3:
                        nxt.append((np.array([a, lo[1], lo[2]], np.float32), np.array([b, hi[1], hi[2]], np.float32)))
                for a, b in ((lo[2], max(lo[2], hlo[2])), (min(hi[2], hhi[2]), hi[2])):
                    if b - a > 1e-3:
                        nxt.append((np.array([x0, lo[1], a], np.float32), np.array([x1, hi[1], b], np.float32)))
            out = nxt
        return out or [(self.lo.copy(), self.hi.copy())]


@dataclasses.dataclass
class PlanModel:
    """A floor plan's host-side description: enough to build the scene of any episode in it."""

    name: str
    floor_y: float
    nav: set                         # reachable cells (gx, gz), grid units of 0.25 m
    fixtures: list[Fixture]
    walls: list[tuple[np.ndarray, np.ndarray]]
    ceiling_y: float
    extent: tuple[np.ndarray, np.ndarray]   # (lo, hi) of the room region in x, z
    assets: dict                     # objectName -> (half, off) fitted in the object's frame

    def to_json(self) -> dict:
        return {"name": self.name, "floor_y": self.floor_y, "ceiling_y": self.ceiling_y,
                "nav": sorted([list(c) for c in self.nav]),
                "fixtures": [f.to_json() for f in self.fixtures],
                "walls": [[_r(a), _r(b)] for a, b in self.walls],
                "extent": [_r(self.extent[0]), _r(self.extent[1])],
                "assets": {k: [_r(h), _r(o)] for k, (h, o) in sorted(self.assets.items())}}

    @classmethod
    def from_json(cls, d: dict) -> "PlanModel":
        f32 = lambda v: np.asarray(v, np.float32)  # noqa: E731
        return cls(d["name"], float(d["floor_y"]), {tuple(c) for c in d["nav"]},
                   [Fixture.from_json(f) for f in d["fixtures"]],
                   [(f32(a), f32(b)) for a, b in d["walls"]], float(d["ceiling_y"]),
                   (f32(d["extent"][0]), f32(d["extent"][1])),
                   {k: (f32(h), f32(o)) for k, (h, o) in d["assets"].items()})


def _r(v) -> list:
    return [round(float(x), 4) for x in np.asarray(v).ravel()]


# -- gathering objectIds ---------------------------------------------------------------------
def _coord_id(entry) -> str | None:
    """The objectId of a planner `coordinate*ObjectId` entry [Type, [x,x,z,z,y,y] * 4]."""
    if not entry or len(entry) != 2 or len(entry[1]) != 6:
        return None
    typ, c = entry
    p = np.array([c[0], c[4], c[2]], np.float64) / 4.0
    key = sizes.pose_key(typ, p)
    if typ in cat.BASINS:
        key = sizes.pose_key(typ.replace("Basin", ""), p) + "|" + typ
    return key


def _planner_coord_ids(trajs: list[dict]) -> list[str]:
    """The objectIds decoded from the plans' `coordinateReceptacleObjectId` entries."""
    out = []
    for t in trajs:
        for h in t.get("plan", {}).get("high_pddl", []):
            cid = _coord_id(h.get("planner_action", {}).get("coordinateReceptacleObjectId"))
            if cid:
                out.append(cid)
    return out


def fixed_object_ids(trajs: list[dict], openable: dict) -> dict[str, str]:
    """objectId -> type of every fixed object the trajectories or openable.json name (a basin
    twin of a named basin, `basin_twins`, is not one of them)."""
    found: dict[str, str] = {}

    def add(oid):
        if not oid or not isinstance(oid, str) or "|" not in oid:
            return
        typ = sizes.id_type(oid)
        if typ in MOVABLE or typ in cat.SLICED_TYPES or typ not in cat.TYPE_ID:
            return
        found.setdefault(oid, typ)

    for oid in openable:
        add(oid)
    for t in trajs:
        for h in t.get("plan", {}).get("high_pddl", []):
            pa = h.get("planner_action", {})
            add(pa.get("objectId"))
            add(pa.get("receptacleObjectId"))
        for low in t.get("plan", {}).get("low_actions", []):
            a = low["api_action"]
            add(a.get("objectId"))
            add(a.get("receptacleObjectId"))
    named = dict(found)
    for cid in _planner_coord_ids(trajs):
        typ = sizes.id_type(cid)
        if typ in MOVABLE or typ not in cat.TYPE_ID or _twin_of(cid, named):
            continue
        found.setdefault(cid, typ)
    out: dict[str, str] = {}
    for oid, typ in sorted(found.items()):   # THOR names some fixtures at two heights
        if not any(t == typ and same_place(o, oid) for o, t in out.items()):
            out[oid] = typ
    return out


def _twin_of(cid: str, named: dict[str, str], reach: float = 0.5) -> str | None:
    """The named basin that the coordinate-derived basin id `cid` is a twin of: the nearest one
    of its type within `reach` metres horizontally, else None (and None for any other type).

    A basin's objectId carries its parent Sink's (or Bathtub's) position; the planner's
    coordinates are the basin's own: in the vendored data up to 0.49 m beside, 0.46 m below to
    0.95 m above. Both name one basin."""
    typ = sizes.id_type(cid)
    if typ not in cat.BASINS:
        return None
    p = sizes.id_pos(cid)
    near = [(float(np.hypot(*(sizes.id_pos(o) - p)[[0, 2]])), o) for o, t in named.items()
            if t == typ]
    near = [(d, o) for d, o in near if d < reach]
    return min(near)[1] if near else None


def basin_twins(trajs: list[dict], ids: dict[str, str]) -> dict[str, str]:
    """Coordinate-derived basin id -> the named basin (of `ids`) it is the same basin as; ids of
    one place (`same_place`) are one twin."""
    out: dict[str, str] = {}
    for cid in sorted(set(_planner_coord_ids(trajs))):
        if any(sizes.id_type(o) == sizes.id_type(cid) and same_place(o, cid)
               for o in list(ids) + list(out)):
            continue                           # a fixture of its own (or one twin already)
        oid = _twin_of(cid, ids)
        if oid is not None:
            out[cid] = oid
    return out


def same_place(a: str, b: str) -> bool:
    """Two objectIds of one type that name the same fixture (x, z within 3 cm, y within 10)."""
    d = np.abs(sizes.id_pos(a) - sizes.id_pos(b))
    return bool(d[0] < 0.03 and d[2] < 0.03 and d[1] < 0.1)


def nav_cells(layout: list, trajs: list[dict]) -> set[tuple[int, int]]:
    cells = {(int(round(x / CELL)), int(round(z / CELL))) for x, z in layout}
    for t in trajs:
        if "plan" not in t:
            ia = t["scene"]["init_action"]
            cells.add((int(round(ia["x"] / CELL)), int(round(ia["z"] / CELL))))
            continue
        for x, z, _, _ in sizes.expert_poses(t):
            cells.add((int(round(x / CELL)), int(round(z / CELL))))
    return cells


# -- geometry helpers ------------------------------------------------------------------------
_FACE_OF_YAW = {0: 4, 90: 0, 180: 5, 270: 1}     # agent looking along yaw sees this face


def front_to_world(half_front: np.ndarray, face: int) -> np.ndarray:
    """(along, vertical, depth) half extents -> world (x, y, z) for a front on `face`."""
    a, v, d = half_front
    return np.array([a, v, d] if face in (4, 5) else [d, v, a], np.float32)


def _facing(oid: str, openable: dict, samples: list[dict], nav: set) -> int:
    if oid in openable:
        return _FACE_OF_YAW[int(round(openable[oid][2])) % 360]
    yaws = [s["yaw"] for s in samples if s["target"] == oid]
    if yaws:
        return _FACE_OF_YAW[Counter(yaws).most_common(1)[0][0] % 360]
    p = sizes.id_pos(oid)
    cells = np.array(sorted(nav), np.float32) * CELL
    d = cells - p[[0, 2]]
    c = d[np.argmin(np.linalg.norm(d, axis=1))]
    if abs(c[0]) > abs(c[1]):
        return 1 if c[0] > 0 else 0
    return 5 if c[1] > 0 else 4


def clear_of_nav(lo: np.ndarray, hi: np.ndarray, nav: set, floor_y: float,
                 margin: float = NAV_MARGIN):
    """Shrink a box standing on the floor (below head height) until no navigable cell centre
    lies within `margin` of its footprint, cutting the side that loses the least."""
    lo, hi = lo.copy(), hi.copy()
    if lo[1] > floor_y + 1.7:
        return lo, hi
    cells = np.array(sorted(nav), np.float32) * CELL
    for _ in range(64):
        inside = ((cells[:, 0] > lo[0] - margin) & (cells[:, 0] < hi[0] + margin)
                  & (cells[:, 1] > lo[2] - margin) & (cells[:, 1] < hi[2] + margin))
        if not inside.any():
            break
        x, z = cells[np.argmax(inside)]
        options = [(hi[0] - (x - margin), 0, "hi", x - margin), ((x + margin) - lo[0], 0, "lo", x + margin),
                   (hi[2] - (z - margin), 2, "hi", z - margin), ((z + margin) - lo[2], 2, "lo", z + margin)]
        best = None
        for cut, ax, side, val in sorted(options, key=lambda o: o[0]):
            nlo, nhi = lo.copy(), hi.copy()
            (nhi if side == "hi" else nlo)[ax] = val
            if nhi[ax] - nlo[ax] < 0.04:
                continue
            best = (nlo, nhi)
            break
        if best is None:       # nothing sensible left: a sliver away from the cell
            break
        lo, hi = best
    return lo, hi


def _cells_of_box(lo, hi) -> list[tuple[int, int]]:
    gx0, gx1 = int(np.floor(lo[0] / CELL + 0.5)), int(np.floor(hi[0] / CELL + 0.5))
    gz0, gz1 = int(np.floor(lo[2] / CELL + 0.5)), int(np.floor(hi[2] / CELL + 0.5))
    return [(gx, gz) for gx in range(gx0, gx1 + 1) for gz in range(gz0, gz1 + 1)]


def _sight_cells(a: np.ndarray, b: np.ndarray) -> list[tuple[int, int]]:
    """Cells crossed by the segment a -> b (x, z): the expert saw b from a, so no wall between."""
    n = int(np.ceil(np.linalg.norm(b - a) / (CELL / 4))) + 1
    pts = a[None] + (b - a)[None] * np.linspace(0, 1, n)[:, None]
    return [(int(round(x / CELL)), int(round(z / CELL))) for x, z in pts]


def _region(nav: set, boxes: list, extra: set) -> set:
    """Cells of the room: navigable cells, furniture and object footprints and the experts'
    lines of sight, closed (holes and notches of one cell filled), then grown by one cell."""
    occ = set(nav) | set(extra)
    for lo, hi in boxes:
        occ.update(_cells_of_box(lo, hi))
    g = np.array(sorted(occ))
    off = g.min(0) - 3
    size = g.max(0) - off + 4
    grid = np.zeros(size, bool)
    grid[g[:, 0] - off[0], g[:, 1] - off[1]] = True

    def dilate(m):
        out = m.copy()
        out[1:] |= m[:-1]
        out[:-1] |= m[1:]
        out[:, 1:] |= m[:, :-1]
        out[:, :-1] |= m[:, 1:]
        return out

    def erode(m):
        return ~dilate(~m)

    closed = erode(dilate(grid)) | grid
    grown = dilate(closed)
    xs, zs = np.nonzero(grown)
    return {(int(x + off[0]), int(z + off[1])) for x, z in zip(xs, zs)}


def _walls(region: set, floor_y: float, ceiling_y: float) -> list[tuple[np.ndarray, np.ndarray]]:
    """Thin boxes along the region's boundary edges, merged into straight runs."""
    edges = defaultdict(list)   # (axis, side, line) -> list of cell indices along the line
    for gx, gz in region:
        if (gx - 1, gz) not in region:
            edges[("x", -1, gx)].append(gz)
        if (gx + 1, gz) not in region:
            edges[("x", 1, gx)].append(gz)
        if (gx, gz - 1) not in region:
            edges[("z", -1, gz)].append(gx)
        if (gx, gz + 1) not in region:
            edges[("z", 1, gz)].append(gx)
    out = []
    h = CELL / 2
    for (axis, side, line), idx in sorted(edges.items()):
        idx = sorted(idx)
        runs, start = [], idx[0]
        for a, b in zip(idx, idx[1:] + [None]):
            if b != a + 1:
                runs.append((start, a))
                start = b
        for a, b in runs:
            edge = line * CELL + side * h
            lo_t, hi_t = (edge, edge + WALL_THICK) if side > 0 else (edge - WALL_THICK, edge)
            lo_s, hi_s = a * CELL - h, b * CELL + h
            if axis == "x":
                out.append((np.array([lo_t, floor_y, lo_s], np.float32),
                            np.array([hi_t, ceiling_y, hi_s], np.float32)))
            else:
                out.append((np.array([lo_s, floor_y, lo_t], np.float32),
                            np.array([hi_s, ceiling_y, hi_t], np.float32)))
    return out


def object_box(pos, half, off, rot) -> tuple[np.ndarray, np.ndarray]:
    """World AABB of an object anchored (ALFRED position) at `pos`, local box (half, off)."""
    r = np.radians(rot)
    c, s = np.cos(r), np.sin(r)
    centre = np.asarray(pos, np.float32) + np.array([c * off[0] + s * off[2], off[1],
                                                     -s * off[0] + c * off[2]], np.float32)
    h = np.array([abs(c) * half[0] + abs(s) * half[2], half[1], abs(s) * half[0] + abs(c) * half[2]],
                 np.float32)
    return centre - h, centre + h


def asset_box(plan_assets: dict, name: str, pos, rot) -> tuple[np.ndarray, np.ndarray]:
    typ = name.rsplit("_", 1)[0]
    half, off = plan_assets.get(name) or sizes.type_prior(typ)
    return object_box(np.array([pos["x"], pos["y"], pos["z"]], np.float32), half, off, rot)


# -- surfaces ---------------------------------------------------------------------------------
def _support(fx: list[Fixture], lo: np.ndarray, hi: np.ndarray, tol_xz: float = 0.05):
    """Index of the fixture an object box [lo, hi] rests on or in, or -1 (closest surface below)."""
    c = (lo + hi) / 2
    best, best_gap = -1, None
    for i, f in enumerate(fx):
        if f.surf_lo is None:
            continue
        if not (f.surf_lo[0] - tol_xz <= c[0] <= f.surf_hi[0] + tol_xz
                and f.surf_lo[2] - tol_xz <= c[2] <= f.surf_hi[2] + tol_xz):
            continue
        gap = lo[1] - f.surf_lo[1]
        top = f.hi[1] if f.type in BINS else f.surf_lo[1] + _TOP_TOL[1]
        if -_TOP_TOL[0] <= gap and lo[1] <= top + 0.02:
            if best_gap is None or gap < best_gap:
                best, best_gap = i, gap
    return best


def _set_surface(f: Fixture) -> None:
    if f.type not in cat.RECEPTACLES:
        return
    if f.type in cat.OPENABLE or f.type in ("GarbageCan", "LaundryHamper"):
        w = 0.02
        f.surf_lo = np.array([f.lo[0] + w, f.lo[1] + w, f.lo[2] + w], np.float32)
        f.surf_hi = np.array([f.hi[0] - w, f.lo[1] + w, f.hi[2] - w], np.float32)
    else:
        f.surf_lo = np.array([f.lo[0], f.hi[1], f.lo[2]], np.float32)
        f.surf_hi = np.array([f.hi[0], f.hi[1], f.hi[2]], np.float32)


def _grow_to_hold(f: Fixture, lo: np.ndarray, hi: np.ndarray, limit: float = 0.3) -> None:
    """Make fixture `f` hold an object box: grow its footprint (and, for a top surface, move the
    top to the object's bottom; for a container, lower the floor) so the object rests in it.
    An openable grows by at most `limit` (it would swallow its neighbours' things)."""
    c = (lo + hi) / 2
    pad = 0.03
    if f.type in cat.OPENABLE:
        reach = np.maximum(np.maximum(f.lo - c, c - f.hi), 0)
        if reach.max() > limit:
            return
    f.lo[[0, 2]] = np.minimum(f.lo[[0, 2]], c[[0, 2]] - pad)
    f.hi[[0, 2]] = np.maximum(f.hi[[0, 2]], c[[0, 2]] + pad)
    if f.type in cat.OPENABLE or f.type in ("GarbageCan", "LaundryHamper"):
        f.lo[1] = min(f.lo[1], lo[1] - 0.02)
        f.hi[1] = max(f.hi[1], hi[1] + 0.01)
    else:
        f.hi[1] = lo[1]
        f.lo[1] = min(f.lo[1], lo[1] - 0.04)
    _set_surface(f)


# -- the converter ------------------------------------------------------------------------------
def _onto_pivot(pivot: np.ndarray, off: np.ndarray, half: np.ndarray, cams: list,
                reach: float = 0.4) -> np.ndarray:
    """A basin's objectId lies inside it, but a box seen only from above fits its recorded
    boxes about as well farther and lower along the line of sight. Slide the fitted box back
    toward the experts' mean eye (by at most `reach` metres) until the pivot is within its
    footprint; the offset is unchanged when it already is or no slide gets it there."""
    inside = lambda o: bool(np.all(np.abs(o[[0, 2]]) <= half[[0, 2]] + 1e-3))  # noqa: E731
    if not cams or inside(off):
        return off
    eye = np.mean(cams, 0) + np.array([0.0, CAMERA_HEIGHT, 0.0], np.float32)
    ray = pivot + off - eye
    ray = ray / max(float(np.linalg.norm(ray)), 1e-6)
    for step in np.linspace(0.0, reach, 41)[1:]:
        if inside(off - step * ray):
            return (off - step * ray).astype(np.float32)
    return off


def plan_model(floor_plan: str, trajs: list[dict], layouts: str | Path | None = None,
               fit_steps: int = 300) -> PlanModel:
    """The host-side model of one floor plan from its layout files and trajectories: fitted
    fixtures that hold what the episodes put on them, carved so that nothing blocks what the
    experts saw, inside walls around the reachable region."""
    trajs = [t for t in trajs if t["scene"]["floor_plan"] == floor_plan]
    try:
        lay = load_layout(floor_plan, layouts)
    except FileNotFoundError as e:
        raise FileNotFoundError(f"{floor_plan}: layout files are missing ({e}); ALFRED's layouts "
                                "for this floor plan are needed to build its scene") from None
    if not trajs:
        raise UserError(f"{floor_plan}: no trajectory in this floor plan; its object positions "
                         "come from the trajectories")
    floor_y = float(np.median([sizes.floor_height(t) for t in trajs]))
    nav = nav_cells(lay["layout"], trajs)
    ids = fixed_object_ids(trajs, lay["openable"])
    twins = basin_twins(trajs, ids)
    fixtures, assets, twin_boxes = _fit_fixtures(trajs, ids, twins, lay["openable"], nav,
                                                 floor_y, fit_steps)
    boxes_seen = _hold_what_lies_on_them(fixtures, trajs, ids, twins, assets, floor_y)
    for f in fixtures:                         # growing may have crept onto the floor cells
        f.lo, f.hi = clear_of_nav(f.lo, f.hi, nav, floor_y)
        if f.surf_lo is not None:              # the surface keeps what it has to hold
            s_lo, s_hi = f.surf_lo, f.surf_hi
            _set_surface(f)
            f.surf_lo[[0, 2]] = np.minimum(s_lo[[0, 2]], f.surf_lo[[0, 2]])
            f.surf_hi[[0, 2]] = np.maximum(s_hi[[0, 2]], f.surf_hi[[0, 2]])
    _carve_for_what_was_seen(fixtures, boxes_seen, trajs, floor_y, twin_boxes)
    for f in fixtures:
        if f.type in SHELVED:
            _fit_shelves(f, boxes_seen)
    return _enclose(floor_plan, floor_y, nav, fixtures, assets, boxes_seen, trajs, lay["objects"])


def _fit_fixtures(trajs, ids, twins, openable, nav, floor_y, fit_steps):
    """(fixtures, assets, twin boxes): every fixed objectId's box fitted to the recorded 2D
    boxes (world frame, from its type's prior), the movable assets' boxes (own frame) where
    the fit stays near the type's, and per basin with twins (`basin_twins`) the type's box at
    each twin's position (where the basin's hole in its counter reaches too)."""
    samples = sizes.instance_samples([t for t in trajs if "plan" in t])
    faces = {oid: _facing(oid, openable, samples, nav) for oid in [*ids, *twins]}
    samples, prior, fits = _fit_to_recorded_boxes(samples, ids, faces, fit_steps)
    fitted = {s["key"] for s in samples}
    fixtures: list[Fixture] = []
    for oid, typ in ids.items():
        half, off = fits.get(oid, prior[oid])
        cams = [s["cam"] for s in samples if s["key"] == oid]
        f = Fixture(oid, typ, *_box_at_pivot(oid, typ, half, off, cams, floor_y), faces[oid],
                    source="fit" if oid in fitted else "prior")
        f.lo, f.hi = clear_of_nav(f.lo, f.hi, nav, floor_y)
        _set_surface(f)
        fixtures.append(f)
    seen_from = defaultdict(list)            # a twin's box: the type's, never fitted
    for cid, oid in twins.items():
        h, o = sizes.type_prior(ids[oid])
        lo, hi = _box_at_pivot(cid, ids[oid], front_to_world(h, faces[cid]), o, [], floor_y)
        seen_from[oid].append(clear_of_nav(lo, hi, nav, floor_y))
    return fixtures, _trusted_assets(fits, prior, ids), dict(seen_from)


def _fit_to_recorded_boxes(samples, ids, faces, fit_steps):
    """(the samples fitted, key -> prior (half, off), key -> fitted (half, off)): one fit of
    every fixed objectId (world frame, its type's prior turned to its front) and every movable
    asset (its own frame) that the samples name."""
    prior = {}
    for oid, typ in ids.items():
        h, o = sizes.type_prior(typ)
        prior[oid] = (front_to_world(h, faces[oid]), o)
    for s in samples:
        if s["key"] not in prior and not sizes.is_fixed(s["type"]):
            prior[s["key"]] = sizes.type_prior(s["type"])
    samples = [s for s in samples if s["key"] in prior]
    weight = {k: 1.0 for k in prior}
    fits = sizes.fit_boxes(samples, sorted(prior), prior, steps=fit_steps, prior_weight=weight)
    return samples, prior, fits


def _trusted_assets(fits, prior, ids) -> dict:
    """The movable assets' fits that stay near their type's size and offset (others are not
    trusted: the type's box is used)."""
    assets = {}
    for k, (half, off) in fits.items():
        if k in ids:
            continue
        ph, po = prior[k]
        ratio = half / np.maximum(ph, 1e-3)
        if np.all((ratio > 0.4) & (ratio < 2.5)) and np.all(np.abs(off - po) < 0.05 + 0.5 * ph.max()):
            assets[k] = (half, off)
    return assets


def _box_at_pivot(oid, typ, half, off, cams, floor_y) -> tuple[np.ndarray, np.ndarray]:
    """The world box (lo, hi) of fixture `oid` from its half extents and offset: the pivot
    lies on or near it (a basin's within its footprint, `_onto_pivot`), on the floor or above."""
    off = off.copy()
    off[[0, 2]] = np.clip(off[[0, 2]], -half[[0, 2]] - 0.25, half[[0, 2]] + 0.25)
    p = sizes.id_pos(oid)
    if typ in cat.BASINS:
        off = _onto_pivot(p, off, half, cams)
    lo, hi = p + off - half, p + off + half
    lo[1] = max(lo[1], floor_y)
    hi[1] = max(hi[1], lo[1] + 0.02)
    return lo, hi


def _hold_what_lies_on_them(fixtures, trajs, ids, twins, assets, floor_y) -> list:
    """Every object pose of every episode (returned as boxes) is held by the fixture the
    expert took it from, else by a fixture whose surface holds it, else by the nearest
    compatible one close by; a top surface is then no higher than what rests on it."""
    boxes_seen = []
    for t in trajs:
        took = _took_from(t, ids, twins)
        for p in t["scene"]["object_poses"]:
            lo, hi = asset_box(assets, p["objectName"], p["position"], p["rotation"]["y"])
            boxes_seen.append((lo, hi))
            key = sizes.pose_key(p["objectName"].rsplit("_", 1)[0], p["position"])
            src = took.get(key)
            idx = {f.object_id: i for i, f in enumerate(fixtures)}
            if src in idx and fixtures[idx[src]].surf_lo is not None:
                if _support([fixtures[idx[src]]], lo, hi) < 0:
                    _grow_to_hold(fixtures[idx[src]], lo, hi)
    for lo, hi in boxes_seen:
        if _support(fixtures, lo, hi) >= 0 or lo[1] < floor_y + 0.05:
            continue
        j = _nearest_holder(fixtures, lo, hi)
        if j >= 0:
            _grow_to_hold(fixtures[j], lo, hi)
    bottoms = defaultdict(list)
    for lo, hi in boxes_seen:
        j = _support(fixtures, lo, hi)
        if j >= 0:
            bottoms[j].append(lo[1])
    for j, bs in bottoms.items():
        f = fixtures[j]
        if f.type not in BINS and min(bs) < f.hi[1]:
            f.hi[1] = max(min(bs), f.lo[1] + 0.02)
            _set_surface(f)
    return boxes_seen


def _carve_for_what_was_seen(fixtures, boxes_seen, trajs, floor_y, twin_boxes=None) -> None:
    """Fixtures give way to the objects that stood in them, to every line of sight from an
    expert's eye to its target, to basins' holes (`twin_boxes` widen a basin's) and to each
    other (shelves become boards)."""
    for f in fixtures:
        if f.type not in BINS:
            for lo, hi in boxes_seen:
                _carve(f, lo, hi)
    for f in fixtures:
        if f.type == "Shelf":                  # shelves are boards, not blocks
            f.lo[1] = max(f.lo[1], f.hi[1] - 0.04)
            _set_surface_keep(f)
    sights = [x for t in trajs if "plan" in t for x in sizes.interactions(t) if x["fresh"]]
    for f in fixtures:                         # nothing stood between an expert and its target
        for x in sights:
            if x["target"] != f.object_id:
                eye = x["cam"] + np.array([0, CAMERA_HEIGHT, 0], np.float32)
                _clear_sight(f, eye, x["pos"])
                if f.type in cat.OPENABLE:
                    _sight_through_front(f, eye, x["pos"])
    _cut_basin_holes(fixtures, twin_boxes)
    vol = lambda b: float(np.prod(b.hi - b.lo))  # noqa: E731
    for f in fixtures:
        if f.type not in BINS:
            for g in fixtures:
                if g is not f and g.type not in cat.BASINS and (
                        g.type in cat.OPENABLE or vol(g) < vol(f)):
                    _carve_fixture(f, g, floor_y)


def _enclose(floor_plan, floor_y, nav, fixtures, assets, boxes_seen, trajs, objects) -> PlanModel:
    """The room around it all: the region the cells, the fixtures, the objects and the lines
    of sight cover (with the layout's objects no episode showed placed in it), its walls and a
    ceiling above the tallest fixture."""
    ceiling_y = max(floor_y + MIN_CEILING, max([f.hi[1] for f in fixtures], default=0.0) + 0.1)
    extra = set()
    for lo, hi in boxes_seen:
        extra.update(_cells_of_box(lo, hi))
    for t in trajs:
        for s in sizes.interactions(t) if "plan" in t else []:
            if s["fresh"]:
                extra.update(_sight_cells(s["cam"][[0, 2]], s["pos"][[0, 2]]))
    region = _region(nav, [(f.lo, f.hi) for f in fixtures], extra)
    _place_missing(fixtures, objects, trajs, region, nav | extra, floor_y, floor_plan)
    region = _region(nav, [(f.lo, f.hi) for f in fixtures], extra)
    walls = _walls(region, floor_y, ceiling_y)
    cells = np.array(sorted(region), np.float32) * CELL
    extent = (cells.min(0) - CELL, cells.max(0) + CELL)
    return PlanModel(floor_plan, floor_y, nav, fixtures, walls, float(ceiling_y), extent, assets)


def _took_from(traj: dict, ids: dict, twins: dict) -> dict[str, str]:
    """objectId of a picked object -> the fixture the expert's plan says it was taken from
    (a basin twin's coordinates name its basin)."""
    out = {}
    for h in traj.get("plan", {}).get("high_pddl", []):
        pa = h.get("planner_action", {})
        if pa.get("action") != "PickupObject":
            continue
        cid = _coord_id(pa.get("coordinateReceptacleObjectId"))
        if not cid:
            continue
        typ = sizes.id_type(cid)
        best = [o for o, t in ids.items() if t == typ and same_place(o, cid)]
        best += [o for c, o in twins.items() if same_place(c, cid)]
        if best:
            out.setdefault(pa.get("objectId"), best[0])
    return out


def _carve(f: Fixture, lo: np.ndarray, hi: np.ndarray) -> None:
    """A solid fixture must not swallow what the episodes show inside it: if the box [lo, hi]
    has its centre inside `f`, lower f's top to its bottom (the thing rests on f) or, when it
    sits low in f, lift f's bottom above it (f is a top over it, like a counter over a
    cabinet). A basin always holds it: its top comes down to the thing's bottom."""
    c = (lo + hi) / 2
    if f.type in cat.BASINS:                   # a basin is a bowl: what it holds lies at its bottom
        if np.all(c[[0, 2]] > f.lo[[0, 2]]) and np.all(c[[0, 2]] < f.hi[[0, 2]]) and (
                f.lo[1] - 0.1 < c[1] < f.hi[1]) and lo[1] < f.hi[1]:
            f.lo[1] = min(f.lo[1], lo[1] - 0.02)
            f.hi[1] = lo[1]
            _set_surface_keep(f)
        return
    if not (np.all(c > f.lo) and np.all(c < f.hi)):
        return
    mid = (f.lo[1] + f.hi[1]) / 2
    if lo[1] >= mid or hi[1] + 0.01 > f.hi[1] - 0.03:
        f.hi[1] = max(lo[1], f.lo[1] + 0.02)
    else:
        f.lo[1] = hi[1] + 0.01
    _set_surface_keep(f)


def _clear_sight(f: Fixture, eye: np.ndarray, target: np.ndarray, stop: float = 0.12,
                 max_loss: float = 0.6) -> None:
    """Cut fixture `f` so the segment from `eye` to `stop` metres short of `target` misses it,
    on the face that loses least volume (unless that is more than `max_loss` of it, or `f`
    holds the target, or the target is in its footprint: then the target is inside f)."""
    if np.all(target > f.lo - 0.05) and np.all(target < f.hi + 0.05):
        return
    for hlo, hhi in f.holes:
        if np.all(target[[0, 2]] > hlo[[0, 2]]) and np.all(target[[0, 2]] < hhi[[0, 2]]):
            return
    seg = _inside_part(f, eye, target, stop)
    if seg is None:
        return
    best = _least_cut(f, seg)
    if best is not None and best[0] <= max_loss:
        f.lo, f.hi = best[1], best[2]
        _set_surface_keep(f)


def _inside_part(f: Fixture, eye: np.ndarray, target: np.ndarray, stop: float):
    """f32[9,3]: points along the part of the segment from `eye` to `stop` metres short of
    `target` that lies inside `f`, or None where none does."""
    d = target - eye
    length = float(np.linalg.norm(d))
    if length <= stop:
        return None
    t_end = 1.0 - stop / length
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / np.where(np.abs(d) < 1e-9, 1e-9, d)
        t0, t1 = (f.lo - eye) * inv, (f.hi - eye) * inv
    near = float(np.max(np.minimum(t0, t1)))
    far = float(np.min(np.maximum(t0, t1)))
    near, far = max(near, 0.0), min(far, t_end)
    if near >= far:
        return None
    return eye[None] + d[None] * np.linspace(near, far, 9)[:, None]


def _least_cut(f: Fixture, seg: np.ndarray):
    """(share of f's volume lost, lo, hi): f cut back on the one face that clears every point
    of `seg` losing least, or None where each cut leaves less than 2 cm."""
    vol = float(np.prod(f.hi - f.lo))
    best = None
    for ax in range(3):
        for side in ("lo", "hi"):
            lo, hi = f.lo.copy(), f.hi.copy()
            if side == "hi":
                hi[ax] = seg[:, ax].min() - 0.01
            else:
                lo[ax] = seg[:, ax].max() + 0.01
            if hi[ax] - lo[ax] < 0.02:
                continue
            loss = 1.0 - float(np.prod(hi - lo)) / vol
            if best is None or loss < best[0]:
                best = (loss, lo, hi)
    return best


def _carve_fixture(f: Fixture, g: Fixture, floor_y: float, share: float = 0.4) -> None:
    """Fixture `f` must not swallow the smaller fixture `g` either. When at least `share` of
    g's volume lies inside f: g standing on the floor is under f (f's bottom rises over it),
    else g stands on f (f's top comes down to g's bottom); less than that, `_carve`'s test."""
    inter = np.clip(np.minimum(f.hi, g.hi) - np.maximum(f.lo, g.lo), 0.0, None)
    vol = float(np.prod(g.hi - g.lo))
    if vol <= 0 or float(np.prod(inter)) < share * vol or f.type in cat.BASINS:
        if g.type in cat.OPENABLE and np.all(inter > 0) and f.type not in cat.BASINS:
            _push_off(f, g)
        _carve(f, g.lo, g.hi)
        return
    if g.lo[1] < floor_y + 0.2:
        f.lo[1] = min(max(f.lo[1], g.hi[1] + 0.01), f.hi[1] - 0.02)
    else:
        f.hi[1] = max(min(f.hi[1], g.lo[1]), f.lo[1] + 0.02)
    _set_surface_keep(f)


def _fit_shelves(f: Fixture, boxes: list, join: float = 0.06, floor_gap: float = 0.1) -> None:
    """The shelves of `f` where the episodes' things stand inside it: its shelf heights are
    their bottoms above its floor (within `join` of each other is one shelf; the MAX_SHELVES
    most used), and its surface spans their centres (THOR's shelves stop short of the door,
    a microwave's plate short of its control panel)."""
    if f.surf_lo is None:
        return
    xz = [0, 2]
    inside = [(lo, hi) for lo, hi in boxes
              if np.all(np.abs(lo + hi - f.lo - f.hi)[xz] < (f.hi - f.lo)[xz])   # centre inside
              and f.surf_lo[1] - 0.05 < lo[1] < f.hi[1] - 0.05]
    if not inside:
        return
    for ax in (0, 2):                           # across and front to back
        cs = [float(lo[ax] + hi[ax]) / 2 for lo, hi in inside]
        f.surf_lo[ax] = max(f.surf_lo[ax], min(cs) - 0.02)
        f.surf_hi[ax] = min(f.surf_hi[ax], max(cs) + 0.02)
    ys = sorted(float(lo[1]) for lo, hi in inside if lo[1] > f.surf_lo[1] + floor_gap)
    groups = []
    for y in ys:
        if groups and y - groups[-1][0] <= join:
            groups[-1].append(y)
        else:
            groups.append([y])
    top = sorted(groups, key=len, reverse=True)[:MAX_SHELVES]
    f.shelves = sorted(float(np.median(g)) for g in top)


def _push_off(f: Fixture, g: Fixture, most: float = 0.1) -> None:
    """Fixture `f` overlaps a corner of the openable `g` (FloorPlan3: a wall shelf's bottom
    6 cm into the microwave under it, hiding what is put in): f's face inside g moves out
    along the axis that needs the least, if that is at most `most` metres and under half
    of f's extent there."""
    best = None
    for a in range(3):
        if (f.lo[a] + f.hi[a]) > (g.lo[a] + g.hi[a]):
            cost, side = g.hi[a] - f.lo[a], 0
        else:
            cost, side = f.hi[a] - g.lo[a], 1
        if best is None or cost < best[0]:
            best = (cost, a, side)
    cost, a, side = best
    if cost > most or cost >= 0.5 * (f.hi[a] - f.lo[a]):
        return
    if side == 0:
        f.lo[a] = g.hi[a]
    else:
        f.hi[a] = g.lo[a]
    _set_surface_keep(f)


def _sight_through_front(f: Fixture, eye: np.ndarray, target: np.ndarray,
                         keep: float = 0.05, max_cut: float = 0.3, margin: float = 0.05) -> None:
    """An expert saw `target` inside the open openable `f` (a vanity or upper cabinet), so
    the line of sight entered through f's front, the only face open in the renderer. When it
    would enter through the top or bottom instead, move the front back along the line until
    the line meets it inside the face, keeping `keep` metres before the target and cutting at
    most `max_cut` metres."""
    if not (np.all(target > f.lo - margin) and np.all(target < f.hi + margin)):
        return
    ax, hi_side = f.front // 2, f.front % 2 == 1
    d = target - eye
    if abs(d[ax]) < 1e-6 or (d[ax] < 0) != hi_side:
        return                                  # the front does not face the expert
    others = [a for a in range(3) if a != ax]
    front = f.hi[ax] if hi_side else f.lo[ax]
    t_front = (front - eye[ax]) / d[ax]
    limit = target[ax] + (keep if hi_side else -keep)
    for t in np.linspace(max(t_front, 0.0), 1.0, 41):
        p = eye + t * d
        if hi_side and p[ax] < limit or not hi_side and p[ax] > limit:
            return
        if all(f.lo[a] + 0.01 < p[a] < f.hi[a] - 0.01 for a in others):
            if abs(p[ax] - front) > max_cut:
                return
            if hi_side:
                f.hi[ax] = min(f.hi[ax], p[ax])
            else:
                f.lo[ax] = max(f.lo[ax], p[ax])
            _set_surface_keep(f)
            return


def _cut_basin_holes(fixtures: list[Fixture], twin_boxes: dict | None = None) -> None:
    """A basin is a hole in every fixture around it that reaches above its floor (a counter),
    but not in an openable, another basin, or the faucet that hangs over it. A basin with
    twins (`basin_twins`) also cuts the holes their boxes would: the experts saw it there."""
    for g in fixtures:
        if g.type not in cat.BASINS:
            continue
        for f in fixtures:
            if f is g or f.type in cat.OPENABLE or f.type in cat.BASINS or f.type == "Faucet":
                continue
            for lo, hi in [(g.lo, g.hi), *(twin_boxes or {}).get(g.object_id, [])]:
                overlap = np.minimum(f.hi, hi) - np.maximum(f.lo, lo)
                if overlap[0] > 0 and overlap[2] > 0 and f.hi[1] > hi[1] - 0.02:
                    f.holes.append(_hole(f, lo, hi))
    for f in fixtures:
        f.holes += _gaps(f.holes)


def _hole(f: Fixture, lo: np.ndarray, hi: np.ndarray, lip: float = 0.06
          ) -> tuple[np.ndarray, np.ndarray]:
    """The footprint a basin's box [lo, hi] cuts out of counter `f`, reaching f's edge where it
    would leave a strip thinner than `lip` (a sliver of counter in front of a basin would hide
    it)."""
    lo, hi = lo.copy(), hi.copy()
    for a in (0, 2):
        if lo[a] - f.lo[a] < lip:
            lo[a] = min(lo[a], f.lo[a] - 0.001)
        if f.hi[a] - hi[a] < lip:
            hi[a] = max(hi[a], f.hi[a] + 0.001)
    return lo, hi


def _gaps(holes: list, lip: float = 0.06) -> list:
    """Footprints of the slivers thinner than `lip` left between two holes side by side (twin
    basins, or one basin fitted twice), so that no 3 cm strip of counter hides a basin."""
    out = []
    for i, (alo, ahi) in enumerate(holes):
        for blo, bhi in holes[i + 1:]:
            for a, b in ((0, 2), (2, 0)):
                lo_b, hi_b = max(alo[b], blo[b]), min(ahi[b], bhi[b])
                g0, g1 = min(ahi[a], bhi[a]), max(alo[a], blo[a])
                if hi_b > lo_b and 0 < g1 - g0 < lip:
                    lo, hi = np.minimum(alo, blo), np.maximum(ahi, bhi)
                    lo[a], hi[a], lo[b], hi[b] = g0 - 0.001, g1 + 0.001, lo_b, hi_b
                    out.append((lo, hi))
    return out


def _set_surface_keep(f: Fixture) -> None:
    """Reset the surface height from the box but keep the surface's grown footprint."""
    if f.surf_lo is None:
        _set_surface(f)
        return
    s_lo, s_hi = f.surf_lo.copy(), f.surf_hi.copy()
    _set_surface(f)
    f.surf_lo[[0, 2]] = np.minimum(s_lo[[0, 2]], f.surf_lo[[0, 2]])
    f.surf_hi[[0, 2]] = np.maximum(s_hi[[0, 2]], f.surf_hi[[0, 2]])


def _nearest_holder(fx: list[Fixture], lo, hi, reach: float = 0.6) -> int:
    c = (lo + hi) / 2
    best, best_d = -1, reach
    for i, f in enumerate(fx):
        if f.surf_lo is None or f.type in cat.OPENABLE or f.type in (
                "SinkBasin", "BathtubBasin", "StoveBurner", "Toaster", "CoffeeMachine"):
            continue
        dx = max(f.lo[0] - c[0], 0, c[0] - f.hi[0])
        dz = max(f.lo[2] - c[2], 0, c[2] - f.hi[2])
        if f.type in BINS:
            dy = max(f.lo[1] - lo[1], 0, lo[1] - f.hi[1])
        else:
            dy = abs(lo[1] - f.hi[1])
        if dy > 0.06:
            continue
        d = float(np.hypot(dx, dz))
        if d < best_d:
            best, best_d = i, d
    return best


def _place_missing(fixtures, types, trajs, region, nav, floor_y, name) -> None:
    """One fixture for each type of objects.json the data never locates."""
    have = {f.type for f in fixtures}
    moved = {p["objectName"].rsplit("_", 1)[0] for t in trajs for p in t["scene"]["object_poses"]}
    rng = np.random.default_rng(_seed(name))
    occupied = set(nav)
    for f in fixtures:
        occupied.update(_cells_of_box(f.lo, f.hi))
    free = sorted(c for c in region if c not in occupied)
    edge = [c for c in sorted(region) if any((c[0] + dx, c[1] + dz) not in region
                                             for dx, dz in ((1, 0), (-1, 0), (0, 1), (0, -1)))]
    for typ in types:
        if typ in have or typ in moved or typ not in cat.TYPE_ID or typ in MOVABLE:
            continue
        basin = next((f for f in fixtures if f.type == typ + "Basin"), None) if typ in (
            "Sink", "Bathtub") else None
        if basin is not None:
            fixtures.append(_bowl_under(basin, typ, floor_y))
            continue
        half, bottom, on_wall = PLACED.get(typ, (tuple(sizes.type_prior(typ)[0]), 0.0, False))
        pool = edge if on_wall or not free else free
        if pool:
            cell = pool[int(rng.integers(len(pool)))]
            fixtures.append(_placed_at(typ, cell, half, bottom, on_wall, region, nav, floor_y))


def _bowl_under(basin: Fixture, typ: str, floor_y: float) -> Fixture:
    """A Sink or Bathtub the data never locates: a thin bowl under its basin."""
    lo, hi = basin.lo.copy(), basin.hi.copy()
    hi[1] = lo[1]
    lo[1] = max(lo[1] - 0.05, floor_y)
    if hi[1] - lo[1] < 0.01:
        hi[1] = lo[1] + 0.01
    return Fixture(sizes.pose_key(typ, (lo + hi) / 2), typ, lo, hi, basin.front, source="placed")


def _placed_at(typ, cell, half, bottom, on_wall, region, nav, floor_y) -> Fixture:
    """A fixture of the hand table's size on free cell `cell`, facing into the room from the
    region's edge (against the wall there when it hangs on one), clear of the nav cells."""
    gx, gz = cell
    c = np.array([gx * CELL, 0.0, gz * CELL], np.float32)
    out = [(dx, dz) for dx, dz in ((1, 0), (-1, 0), (0, 1), (0, -1)) if (gx + dx, gz + dz) not in region]
    face = 4
    if out:
        dx, dz = out[0]
        face = {(1, 0): 0, (-1, 0): 1, (0, 1): 4, (0, -1): 5}[(dx, dz)]
        if on_wall:
            c[0] += dx * (CELL / 2 - half[2])
            c[2] += dz * (CELL / 2 - half[2])
    h = front_to_world(np.asarray(half, np.float32), face)
    h[[0, 2]] = np.minimum(h[[0, 2]], [0.6, 0.6]) if not on_wall else h[[0, 2]]
    lo = np.array([c[0] - h[0], floor_y + bottom, c[2] - h[2]], np.float32)
    hi = np.array([c[0] + h[0], floor_y + bottom + 2 * h[1], c[2] + h[2]], np.float32)
    lo, hi = clear_of_nav(lo, hi, nav, floor_y)
    f = Fixture(sizes.pose_key(typ, (lo + hi) / 2), typ, lo, hi, face, source="placed")
    _set_surface(f)
    return f


def _seed(name: str) -> int:
    import zlib
    return zlib.crc32(name.encode())


# -- building ----------------------------------------------------------------------------------
def add_bin(sb: SceneBuilder, f: Fixture, wall: float = 0.02) -> int:
    """An open-topped container (garbage can, hamper, basin): a floor slab up to its surface
    and four thin walls, so what lies inside shows from above."""
    lo, hi = f.lo, f.hi
    s_y = f.surf_lo[1] if f.surf_lo is not None else lo[1] + wall
    s_y = min(max(s_y, lo[1] + 0.005), hi[1] - 0.005)
    surf = (np.array([lo[0] + wall, s_y, lo[2] + wall], np.float32),
            np.array([hi[0] - wall, s_y, hi[2] - wall], np.float32))
    if f.surf_lo is not None:
        surf = (np.array([f.surf_lo[0], s_y, f.surf_lo[2]], np.float32),
                np.array([f.surf_hi[0], s_y, f.surf_hi[2]], np.float32))
    i = sb.add_object(f.type, lo, hi, object_id=f.object_id, surface=surf)
    sb.add_box(i, lo, [hi[0], s_y, hi[2]])
    w = np.minimum(wall, (hi - lo) / 4)
    sb.add_box(i, [lo[0], s_y, lo[2]], [lo[0] + w[0], hi[1], hi[2]], shade=0.9)
    sb.add_box(i, [hi[0] - w[0], s_y, lo[2]], [hi[0], hi[1], hi[2]], shade=0.9)
    sb.add_box(i, [lo[0], s_y, lo[2]], [hi[0], hi[1], lo[2] + w[2]], shade=0.9)
    sb.add_box(i, [lo[0], s_y, hi[2] - w[2]], [hi[0], hi[1], hi[2]], shade=0.9)
    return i


def add_plan(sb: SceneBuilder, plan: PlanModel) -> dict[str, int]:
    """Add the floor plan's shell and fixtures to a builder; returns objectId -> index."""
    lo, hi = plan.extent
    fy, cy = plan.floor_y, plan.ceiling_y
    sb.floor_y = fy
    sb.nav = set(plan.nav)
    sb.add_block("Floor", [lo[0], fy - 0.05, lo[1]], [hi[0], fy, hi[1]], object_id="Floor")
    sb.add_block("Ceiling", [lo[0], cy, lo[1]], [hi[0], cy + 0.05, hi[1]], object_id="Ceiling")
    if plan.walls:
        wlo = np.min([w[0] for w in plan.walls], 0)
        whi = np.max([w[1] for w in plan.walls], 0)
        wall = sb.add_object("Wall", wlo, whi, object_id="Wall")
        for a, b in plan.walls:
            sb.add_box(wall, a, b)
    index = {f.object_id: _add_fixture(sb, f) for f in plan.fixtures}
    basins = [(i, f) for f in plan.fixtures for i in [index[f.object_id]]
              if f.type in cat.BASINS]
    for f in plan.fixtures:
        if f.type == "Faucet" and basins:
            p = ((f.lo + f.hi) / 2)[[0, 2]]
            j = min(basins, key=lambda b: _footprint_distance(p, b[1]))[0]
            sb.link_basin(index[f.object_id], j)
    return index


def _add_fixture(sb: SceneBuilder, f: Fixture) -> int:
    """One fixture as the builder's object: an openable (with its shelves), an open bin, or
    solid boxes (its box less its holes)."""
    if f.type in cat.OPENABLE:
        i = add_openable(sb, f.type, f.lo, f.hi, f.front, object_id=f.object_id)
        sb.objs[i].shelves = tuple(f.shelves)
        if f.surf_lo is not None:
            sb.objs[i].surf_lo, sb.objs[i].surf_hi = f.surf_lo.copy(), f.surf_hi.copy()
        return i
    if f.type in BINS:
        return add_bin(sb, f)
    surface = None if f.surf_lo is None else (f.surf_lo, f.surf_hi)
    i = sb.add_object(f.type, f.lo, f.hi, object_id=f.object_id, surface=surface)
    for lo, hi in f.boxes():
        sb.add_box(i, lo, hi)
    return i


def _footprint_distance(p: np.ndarray, f: Fixture) -> tuple[float, float]:
    """(distance from the point (x, z) to f's footprint, to its centre): a faucet stands at
    the edge of the basin it washes, which need not be the basin whose centre is nearest."""
    lo, hi = f.lo[[0, 2]], f.hi[[0, 2]]
    edge = float(np.linalg.norm(np.maximum(np.maximum(lo - p, p - hi), 0.0)))
    return edge, float(np.linalg.norm((lo + hi) / 2 - p))


def build_plan_scene(plan: PlanModel, cfg: SimConfig):
    sb = SceneBuilder(plan.name, seed=0, room_type=room_type(plan.name))
    add_plan(sb, plan)
    scene, info = _build(sb, cfg)
    info.extra["plan"] = plan
    return scene, info


def _build(sb: SceneBuilder, cfg: SimConfig):
    try:
        return sb.build(cfg)
    except ValueError as e:
        raise ValueError(f"{e}; ALFRED scenes need larger capacities: use "
                         f"escape_jax.alfred.scenes.alfred_config(cfg)") from None


def build_scene(floor_plan: str, trajs: list[dict], layouts: str | Path | None = None,
                cfg: SimConfig | None = None):
    """(Scene, SceneInfo) of a floor plan's fixed part; `info.extra["plan"]` is its `PlanModel`
    (episode objects are added by `escape_jax.alfred.episode.episode_scene`)."""
    cfg = cfg or alfred_config()
    return build_plan_scene(plan_model(floor_plan, trajs, layouts), cfg)


def build_all(data=None, layouts=None, out: str | Path | None = None, split: str = "train",
              limit: int | None = None) -> dict:
    """Build every floor plan of a split and write each `PlanModel` as JSON under `out`
    (`<FloorPlanN>.json`, plus `summary.json`). Returns the summary."""
    from escape_jax.alfred.data import load_trajectories

    trajs = load_trajectories(split, data)
    by = defaultdict(list)
    for t in trajs:
        by[t["scene"]["floor_plan"]].append(t)
    plans = sorted(by, key=lambda n: int(n.replace("FloorPlan", "")))[:limit]
    out = Path(out) if out else None
    if out:
        out.mkdir(parents=True, exist_ok=True)
    summary = {}
    for name in plans:
        plan = plan_model(name, by[name], layouts)
        summary[name] = {"fixtures": len(plan.fixtures), "walls": len(plan.walls),
                         "nav": len(plan.nav), "trajectories": len(by[name]),
                         "fitted": sum(f.source == "fit" for f in plan.fixtures)}
        if out:
            (out / f"{name}.json").write_text(json.dumps(plan.to_json()))
    if out:
        (out / "summary.json").write_text(json.dumps(summary, indent=1))
    return summary


def load_plan(path: str | Path) -> PlanModel:
    return PlanModel.from_json(read_json(Path(path)))

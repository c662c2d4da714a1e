"""Sampling ALFRED tasks for procedural rooms, with a template goal sentence.

The task is drawn first (from what the room type can hold), then the room is generated to
contain what it needs: the target objects (two for pick_two, a knife when sliced, the movable
receptacle), the parent receptacle, and the microwave / fridge / sink / lamp of the task type.
Targets follow ALFRED's rules: `GOALS_VALID` per room type, receptacle compatibility
(categories.RECEPTACLE_OBJECTS), heatable/coolable/cleanable sets, ALFRED's 24 parent targets,
and only Apple, Bread, Lettuce, Potato and Tomato are ever sliced.
"""

from __future__ import annotations

import dataclasses
import re

import numpy as np

from escape_jax import categories as cat
from escape_jax.sim import rooms

GOALS_VALID = {
    "pick_and_place_simple": ("Kitchen", "LivingRoom", "Bedroom", "Bathroom"),
    "pick_two_obj_and_place": ("Kitchen", "LivingRoom", "Bedroom", "Bathroom"),
    "look_at_obj_in_light": ("LivingRoom", "Bedroom"),
    "pick_clean_then_place_in_recep": ("Kitchen", "Bathroom"),
    "pick_heat_then_place_in_recep": ("Kitchen",),
    "pick_cool_then_place_in_recep": ("Kitchen",),
    "pick_and_place_with_movable_recep": ("Kitchen", "LivingRoom", "Bedroom"),
}
PARENT_TARGETS = frozenset((
    "ArmChair", "BathtubBasin", "Bed", "Cabinet", "Cart", "CoffeeMachine", "CoffeeTable",
    "CounterTop", "Desk", "DiningTable", "Drawer", "Dresser", "Fridge", "GarbageCan", "Microwave",
    "Ottoman", "Safe", "Shelf", "SideTable", "SinkBasin", "Sofa", "StoveBurner", "Toilet",
    "ToiletPaperHanger"))
# the appliance each state-changing task needs, which is then no parent of it
_STATION = {"pick_clean_then_place_in_recep": "SinkBasin",
            "pick_heat_then_place_in_recep": "Microwave",
            "pick_cool_then_place_in_recep": "Fridge"}
_AFFORD = {"pick_clean_then_place_in_recep": cat.CLEANABLE,
           "pick_heat_then_place_in_recep": cat.HEATABLE,
           "pick_cool_then_place_in_recep": cat.COOLABLE}
SLICED_PROB = 0.3


def words(type_name: str) -> str:
    """'AlarmClock' -> 'alarm clock', 'TVStand' -> 'tv stand'."""
    return re.sub(r"(?<=[a-z])(?=[A-Z])|(?<=[A-Z])(?=[A-Z][a-z])", " ", type_name).lower()


@dataclasses.dataclass(frozen=True)
class TaskSpec:
    """A sampled task as ALFRED's pddl_params, plus what the room must hold for it."""

    task_type: str
    object_target: str
    parent_target: str = ""
    mrecep_target: str = ""
    toggle_target: str = ""
    object_sliced: bool = False
    goal: str = ""
    require: tuple[str, ...] = ()
    require_furniture: tuple[str, ...] = ()
    avoid: tuple[tuple[str, tuple[str, ...]], ...] = ()

    @property
    def pddl_params(self) -> dict:
        return {"object_target": self.object_target, "parent_target": self.parent_target,
                "mrecep_target": self.mrecep_target, "toggle_target": self.toggle_target,
                "object_sliced": self.object_sliced}

    @property
    def avoid_parent(self) -> dict:
        return {k: v for k, v in self.avoid}

    @property
    def target_type(self) -> str:
        return self.object_target + ("Sliced" if self.object_sliced else "")

    def to_task(self):
        from escape_jax.sim.tasks import task_from_pddl
        return task_from_pddl(self.task_type, self.pddl_params)


_INSIDE = frozenset(("Fridge", "Cabinet", "Drawer", "Microwave", "Safe", "Box", "GarbageCan",
                     "SinkBasin", "BathtubBasin", "Bowl", "Cup", "Mug", "Pot", "Pan",
                     "LaundryHamper"))


def _where(recep: str) -> str:
    return f"{'in' if recep in _INSIDE else 'on'} the {words(recep)}"


def goal_sentence(spec: TaskSpec) -> str:
    o = words(spec.object_target)
    obj = f"slice of {o}" if spec.object_sliced else o
    p = _where(spec.parent_target) if spec.parent_target else ""
    t = spec.task_type
    if t == "pick_and_place_simple":
        return f"Put a {obj} {p}."
    if t == "pick_two_obj_and_place":
        two = f"two slices of {o}" if spec.object_sliced else f"two {o}s"
        return f"Put {two} {p}."
    if t == "look_at_obj_in_light":
        return f"Examine the {obj} under the light of the {words(spec.toggle_target)}."
    if t == "pick_and_place_with_movable_recep":
        return f"Put the {obj} in a {words(spec.mrecep_target)} and put it {p}."
    adj = {"pick_clean_then_place_in_recep": "clean", "pick_heat_then_place_in_recep": "hot",
           "pick_cool_then_place_in_recep": "cold"}[t]
    return f"Put a {adj} {obj} {p}."


def sample_task(room_type: str, rng: np.random.Generator, task_type: str | None = None) -> TaskSpec:
    """One task valid for the room type (ALFRED's GOALS_VALID), with satisfiable targets."""
    if room_type not in rooms.ROOMS:
        raise ValueError(f"unknown room type {room_type!r}; known: {rooms.ROOM_TYPES}")
    valid = [t for t, where in GOALS_VALID.items() if room_type in where]
    if task_type is None:
        task_type = valid[int(rng.integers(len(valid)))]
    elif task_type not in cat.TASK_ID:
        raise ValueError(f"unknown task type {task_type!r}; known: {cat.TASK_TYPES}")
    elif task_type not in valid:
        raise ValueError(f"{task_type} is not valid in a {room_type} (ALFRED allows: {valid})")
    tb = cat.type_tables()
    accepts = lambda r, o: bool(tb["can_contain"][cat.TYPE_ID[r], cat.TYPE_ID[o]])  # noqa: E731
    pool = rooms.SMALL_POOL[room_type]
    furniture = rooms.provided_types(room_type)
    parents_all = sorted(PARENT_TARGETS & furniture)
    knives = [k for k in ("Knife", "ButterKnife") if k in pool]
    for _ in range(200):
        sliced = (task_type != "look_at_obj_in_light" and bool(knives)
                  and rng.random() < SLICED_PROB)
        objs = [o for o in pool
                if o in cat.PICKUPABLE and o not in cat.MOVABLE_RECEPTACLES | {"Box"}]
        if sliced:
            objs = [o for o in objs if o in cat.SLICE_OF]
        target = lambda o: o + "Sliced" if sliced else o  # noqa: E731
        if task_type in _AFFORD:
            objs = [o for o in objs if target(o) in _AFFORD[task_type]]
        if task_type == "pick_two_obj_and_place":   # two big ones rarely fit one seat or shelf
            objs = [o for o in objs if max(rooms.SIZES[o]) < 0.45]
        if not objs:
            continue
        obj = objs[int(rng.integers(len(objs)))]
        tgt = target(obj)
        mrecep = toggle = ""
        station = _STATION.get(task_type)
        if task_type == "pick_and_place_with_movable_recep":
            ms = sorted(m for m in cat.MOVABLE_RECEPTACLES & set(pool)
                        if accepts(m, tgt) and m != obj)
            if not ms:
                continue
            mrecep = ms[int(rng.integers(len(ms)))]
            ps = [p for p in parents_all if accepts(p, mrecep)]
        elif task_type == "look_at_obj_in_light":
            lamps = sorted(furniture & {"DeskLamp", "FloorLamp"})
            toggle = lamps[int(rng.integers(len(lamps)))]
            ps = [""]
        else:
            ps = [p for p in parents_all if accepts(p, tgt) and p != station]
        if not ps:
            continue
        parent = ps[int(rng.integers(len(ps)))]
        require = (obj,) * (2 if task_type == "pick_two_obj_and_place" else 1)
        if sliced:
            require += (knives[int(rng.integers(len(knives)))],)
        if mrecep:
            require += (mrecep,)
        furn = tuple(x for x in (parent, station, toggle) if x)
        avoid_types = tuple(x for x in (parent, station) if x)
        avoid = ((obj, avoid_types),) + (((mrecep, (parent,)),) if mrecep else ())
        # each required object needs somewhere to start that is not one it must avoid
        sources = []
        for thing, bad in avoid:
            ok = sorted(r for r in furniture & cat.RECEPTACLES
                        if accepts(r, thing) and r not in bad)
            if not ok:
                break
            always = rooms.always_present(room_type)
            if not any(r in always or r in furn for r in ok):
                sources.append(ok[int(rng.integers(len(ok)))])
        else:
            furn += tuple(sources)
            sources = None
        if sources is not None:
            continue
        spec = TaskSpec(task_type, obj, parent, mrecep, toggle, sliced, "", require, furn, avoid)
        return dataclasses.replace(spec, goal=goal_sentence(spec))
    raise RuntimeError(f"could not sample a {task_type} task for a {room_type}")


def check_task(spec: TaskSpec, info) -> None:
    """Raise if the scene lacks something the task needs (a clear message, not a bad episode)."""
    have = [t for t in info.types if t]
    need = list(spec.require) + list(spec.require_furniture)
    for t in set(need):
        if have.count(t) < need.count(t):
            raise ValueError(f"scene {info.name} has {have.count(t)} {t}, task {spec.task_type} "
                             f"needs {need.count(t)}")

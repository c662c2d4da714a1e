"""ALFRED's 7 task types and their goal conditions, counted exactly as ALFRED's `env/tasks.py`.

ALFRED matches objects by *substring of objectId* (`get_objects_with_name_and_prop`), so "Pot"
also matches Potato and "Knife" also matches ButterKnife. We reproduce that at the type level:
an objectId contains its type, a slice's id also contains its whole's type
(`Apple|..|AppleSliced_1`) and a basin's id its sink's (`Sink|..|SinkBasin`). "Contained in"
means a direct parent (THOR's `receptacleObjectIds`). Success is `s == ts`, checked at the end.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from escape_jax import categories as cat
from escape_jax.config import SimConfig
from escape_jax.errors import UserError
from escape_jax.sim.actions import object_distance, pixel_counts
from escape_jax.sim.state import WorldState

_ID_PREFIX = {"SinkBasin": "Sink|", "BathtubBasin": "Bathtub|",
              **{piece: whole + "|" for whole, piece in cat.SLICE_OF.items()}}


@struct.dataclass
class Task:
    """A task's parameters as type ids (-1 where the task has none)."""

    task_type: jax.Array     # i32 index into categories.TASK_TYPES
    object_type: jax.Array   # i32: the target's name ("AppleSliced" when sliced)
    parent_type: jax.Array
    mrecep_type: jax.Array
    toggle_type: jax.Array
    sliced: jax.Array        # bool


def task_from_pddl(task_type: str, pddl: dict) -> Task:
    """A `Task` from a trajectory's `task_type` and `pddl_params`; unknown names raise."""
    if task_type not in cat.TASK_ID:
        raise UserError(f"unknown task type {task_type!r}; known: {cat.TASK_TYPES}")

    def tid(key, suffix=""):
        name = pddl.get(key) or ""
        if not name:
            return -1
        name = name + suffix
        if name not in cat.TYPE_ID:
            raise UserError(f"pddl_params.{key}={name!r} is not an object type")
        return cat.TYPE_ID[name]

    sliced = bool(pddl.get("object_sliced", False))
    obj = tid("object_target", "Sliced" if sliced else "")
    if obj < 0:
        raise UserError("pddl_params.object_target is empty")
    return Task(task_type=jnp.int32(cat.TASK_ID[task_type]), object_type=jnp.int32(obj),
                parent_type=jnp.int32(tid("parent_target")),
                mrecep_type=jnp.int32(tid("mrecep_target")),
                toggle_type=jnp.int32(tid("toggle_target")), sliced=jnp.bool_(sliced))


@functools.lru_cache(maxsize=None)
def name_match_table() -> np.ndarray:
    """bool[T+1, T]: type-name row matches objects of type column (last row: no name)."""
    n = cat.NUM_SIM_TYPES
    ids = [_ID_PREFIX.get(t, "") + t for t in cat.SIM_TYPES]
    table = np.zeros((n + 1, n), bool)
    for r, name in enumerate(cat.SIM_TYPES):
        table[r] = [name in s for s in ids]
    return table


def visible_objects(state: WorldState, instance: jax.Array, cfg: SimConfig) -> jax.Array:
    """bool[O]: THOR's `visible`: in the current frame and within the visibility distance."""
    n = state.obj_active.shape[0]
    counts = pixel_counts(instance, n)
    dist = jax.vmap(lambda o: object_distance(state, o, cfg.camera_height))(jnp.arange(n))
    return (counts > 0) & (dist <= cfg.visibility_distance)


def goal_conditions(state: WorldState, task: Task, visible: jax.Array) -> tuple[jax.Array, jax.Array]:
    """(satisfied s, total ts) of ALFRED's goal conditions for `task` in `state`."""
    tb = cat.type_tables()
    match = jnp.asarray(name_match_table())
    n_types = cat.NUM_SIM_TYPES
    types = state.scene.obj_type
    active = state.obj_active

    def named(name, prop):
        row = match[jnp.where(name < 0, n_types, name)]
        return active & jnp.asarray(tb[prop])[types] & row[types]

    pick = named(task.object_type, "pickupable")
    recs = named(task.parent_type, "receptacle")
    movs = named(task.mrecep_type, "pickupable")
    togs = named(task.toggle_type, "toggleable")
    n = types.shape[0]
    inside = state.obj_parent[:, None] == jnp.arange(n)[None, :]           # [child, parent]

    p_in_r = pick[:, None] & recs[None, :] & inside
    placed = jnp.any(p_in_r, axis=1)                                        # per target object
    n_sliced = jnp.sum(pick & jnp.asarray([("Sliced" in t) for t in cat.SIM_TYPES])[types])
    sl = task.sliced.astype(jnp.int32)
    sliced1 = sl * (n_sliced >= 1)

    def state_task(done_set):
        done = pick & done_set
        return (jnp.any(placed).astype(jnp.int32) + jnp.any(done) + jnp.any(placed & done)
                + sliced1, 3 + sl)

    simple = (jnp.any(placed).astype(jnp.int32) + sliced1, 1 + sl)
    per_recep = jnp.sum(p_in_r, axis=0)
    two = (jnp.minimum(jnp.max(jnp.where(recs, per_recep, 0)), 2) + sl * jnp.minimum(n_sliced, 2),
           2 + 2 * sl)
    holding = (state.held >= 0) & pick[jnp.maximum(state.held, 0)]
    look = (holding.astype(jnp.int32) + jnp.any(togs & state.obj_on & visible) + sliced1, 2 + sl)
    p_in_m = pick[:, None] & movs[None, :] & inside                         # [p, m]
    m_in_r = movs[:, None] & recs[None, :] & inside                         # [m, r]
    m_placed = jnp.any(m_in_r, axis=1)
    movable = (jnp.any(p_in_m).astype(jnp.int32) + jnp.any(m_placed)
               + jnp.any(p_in_m & m_placed[None, :]) + sliced1, 3 + sl)
    options = [simple, two, look, state_task(state.cleaned), state_task(state.heated),
               state_task(state.cooled), movable]
    s = jnp.stack([jnp.asarray(o[0], jnp.int32) for o in options])[task.task_type]
    ts = jnp.stack([jnp.asarray(o[1], jnp.int32) for o in options])[task.task_type]
    return s, ts

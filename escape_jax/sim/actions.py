"""ALFRED's 13 actions as one pure, branch-free, vmappable function.

`apply_action(state, action, mask, instance, cfg)` computes every action's outcome and selects
the chosen one with masks (under `vmap`, `lax.switch` would run every branch anyway). The mask
of an interaction is resolved as ALFRED's `va_interact` does: IoU of the mask against each
instance in the current view's instance image, the held object and non-interactable objects
left out, the top-IoU object taken, and it must lie within the 1.5 m visibility distance.

`Action` is the one table of the actions and `Error` that of their failures. Failures follow
ALFRED: the state is unchanged, `success` is False and `error` is an `Error` id;
every action but Stop counts as a step; 10 failures or 1000 steps end the episode.
"""

from __future__ import annotations

import enum

import jax
import jax.numpy as jnp

from escape_jax import categories as cat, geometry
from escape_jax.config import SimConfig
from escape_jax.sim.state import NO_SHELF, WorldState, cell_of

class Action(enum.IntEnum):
    """ALFRED's 13 actions in ALFRED's order, the one table of them: the value is the id the
    step takes, `alfred` ALFRED's name (what `Env.step` takes), `api` THOR's call in ALFRED's
    trajectories, `interactive` whether it needs a mask. A new action is a row here, its
    failures in `apply_action`'s `checks` and its effect below them."""

    def __new__(cls, alfred: str, api: str, interactive: bool = False):
        obj = int.__new__(cls, len(cls.__members__))
        obj._value_ = len(cls.__members__)
        obj.alfred, obj.api, obj.interactive = alfred, api, interactive
        return obj

    MOVE = "MoveAhead_25", "MoveAhead"
    ROT_L = "RotateLeft_90", "RotateLeft"
    ROT_R = "RotateRight_90", "RotateRight"
    LOOK_UP = "LookUp_15", "LookUp"
    LOOK_DOWN = "LookDown_15", "LookDown"
    PICKUP = "PickupObject", "PickupObject", True
    PUT = "PutObject", "PutObject", True
    OPEN = "OpenObject", "OpenObject", True
    CLOSE = "CloseObject", "CloseObject", True
    TOGGLE_ON = "ToggleObjectOn", "ToggleObjectOn", True
    TOGGLE_OFF = "ToggleObjectOff", "ToggleObjectOff", True
    SLICE = "SliceObject", "SliceObject", True
    STOP = "Stop", ""


class Error(enum.IntEnum):
    """Why an action failed; the value is the step's error id, `message` ALFRED's wording."""

    def __new__(cls, message: str):
        obj = int.__new__(cls, len(cls.__members__))
        obj._value_ = len(cls.__members__)
        obj.message = message
        return obj

    OK = ""
    DONE = "the episode is over"
    BLOCKED = "MoveAhead blocked: the cell ahead is not navigable"
    LOOK_UP = "cannot look up further than -30 degrees"
    LOOK_DOWN = "cannot look down further than 60 degrees"
    BAD_MASK = "Bad interact mask: no interactable object under the mask"
    FAR = "the target is farther than the 1.5 m visibility distance"
    NOT_PICKUP = "the target cannot be picked up"
    HAND_FULL = "the hand already holds an object"
    HAND_EMPTY = "nothing in hand to put"
    NOT_RECEP = "the target is not a receptacle"
    INCOMPATIBLE = "the receptacle does not accept this object type"
    RECEP_CLOSED = "the receptacle is closed"
    NOT_OPENABLE = "the target cannot be opened"
    ALREADY_OPEN = "the target is already open"
    ALREADY_CLOSED = "the target is already closed"
    NOT_TOGGLE = "the target cannot be toggled"
    ALREADY_ON = "the target is already on"
    ALREADY_OFF = "the target is already off"
    NOT_SLICEABLE = "the target cannot be sliced"
    ALREADY_SLICED = "the target is already sliced"
    NO_KNIFE = "slicing needs a Knife or ButterKnife in hand"
    UNKNOWN = "unknown action"


# Views of the two tables, by ALFRED's names.
ACTIONS = tuple(a.alfred for a in Action)
ACTION_ID = {a.alfred: a for a in Action}
API_ACTION = {a.api: a for a in Action if a.api}
INTERACTIVE = frozenset(a for a in Action if a.interactive)
ERRORS = tuple(e.message for e in Error)

_HEADING = jnp.array([[0, 1], [1, 0], [0, -1], [-1, 0]], jnp.int32)  # (dx, dz) for yaw/90
_INTERACTABLE_KEYS = ("pickupable", "receptacle", "openable", "toggleable", "sliceable")


def _tables():
    t = cat.type_tables()
    out = {k: jnp.asarray(v) for k, v in t.items()}
    out["interactable"] = jnp.asarray(
        sum(t[k].astype(int) for k in _INTERACTABLE_KEYS) > 0)
    return out


def descendants(state: WorldState, root: jax.Array, depth: int = 3) -> jax.Array:
    """bool[O]: objects whose parent chain (up to `depth` levels) reaches `root` (root excluded)."""
    out = jnp.zeros_like(state.obj_active)
    parent = state.obj_parent
    for _ in range(depth):
        out = out | ((parent == root) & (root >= 0))
        parent = jnp.where(parent >= 0, state.obj_parent[jnp.maximum(parent, 0)], -1)
    return out


def pixel_counts(instance: jax.Array, n: int) -> jax.Array:
    """i32[n]: pixels of each object in an instance image (-1 = nothing is not counted)."""
    return jax.ops.segment_sum(jnp.ones(instance.size, jnp.int32), instance.reshape(-1) + 1,
                               num_segments=n + 1)[1:]


def interactable_now(state: WorldState) -> jax.Array:
    """bool[n]: objects an interaction may target (interactable type, active, not held)."""
    n = state.obj_active.shape[0]
    ok = _tables()["interactable"][state.scene.obj_type] & state.obj_active
    return ok & (jnp.arange(n) != state.held)


def resolve_mask(state: WorldState, mask: jax.Array, instance: jax.Array) -> tuple[jax.Array, jax.Array]:
    """(target index, found): the top-IoU interactable instance under `mask`, held object excluded."""
    n = state.obj_active.shape[0]
    ids = instance.reshape(-1) + 1                        # -1 (nothing) -> bucket 0
    m = mask.reshape(-1).astype(jnp.float32)
    inter = jax.ops.segment_sum(m, ids, num_segments=n + 1)[1:]
    area = pixel_counts(instance, n).astype(jnp.float32)
    iou = inter / jnp.maximum(area + m.sum() - inter, 1.0)
    ok = (inter > 0) & interactable_now(state)
    score = jnp.where(ok, iou, -1.0)
    return jnp.argmax(score).astype(jnp.int32), jnp.any(ok)


def object_distance(state: WorldState, obj: jax.Array, camera_height: float) -> jax.Array:
    """Horizontal distance from the agent to the nearest point of the object's bounding box.

    THOR's visibility distance is a cylinder around the agent's vertical axis, so height does
    not count (replaying ALFRED's experts confirms it: 46 valid_seen interactions between 1.5 m
    in 3D and 1.5 m horizontally succeed in THOR).
    """
    del camera_height
    half = state.scene.obj_half[obj]
    pos = state.obj_pos[obj]
    xz = jnp.array([0, 2])
    nearest = jnp.clip(state.agent_xz, pos[xz] - half[xz], pos[xz] + half[xz])
    return jnp.linalg.norm(state.agent_xz - nearest)


# THOR's agent transform stands this far above the floor; a put tries the receptacle's spawn
# points nearest it first (`init_action.y` is the floor + 0.901).
AGENT_BODY_HEIGHT = 0.901
_PUT_GRID = 5


def _placement(state: WorldState, recep: jax.Array, obj: jax.Array, instance: jax.Array,
               cfg: SimConfig) -> jax.Array:
    """Where a put object lands, by THOR's rule: of a grid of points on the receptacle's floor
    and on each of its shelves (`Scene.shelf_y`) where the object fits inside, those the camera
    sees (in the view and not hidden, by the frame `instance`) within the visibility distance
    are tried nearest the agent's body first; the first one free of other things is taken.
    Without such a point, the free one nearest the agent, else the freest."""
    sc = state.scene
    tb, rtype = _tables(), sc.obj_type[recep]
    lo, hi = sc.surf_lo[recep], sc.surf_hi[recep]
    top = sc.obj_pos0[recep, 1] + 2 * sc.obj_half[recep, 1]
    shelves = sc.shelf_y[recep]
    real_level = jnp.concatenate([jnp.ones(1, bool), shelves > NO_SHELF / 2])
    levels = jnp.concatenate([lo[1:2] + tb["put_lift"][rtype], shelves])                # [L]
    above = jnp.concatenate([jnp.where(real_level[1:], levels[1:], top), top[None]])
    fits = real_level & (above - levels >= 2 * sc.obj_half[obj, 1])         # room under the next
    inset = jnp.minimum(sc.obj_half[obj], 0.5 * (hi - lo))
    f = jnp.linspace(0.0, 1.0, _PUT_GRID)
    fx, fz = jnp.meshgrid(f, f, indexing="ij")
    L, G = levels.shape[0], _PUT_GRID * _PUT_GRID
    x = lo[0] + inset[0] + fx.ravel() * (hi[0] - lo[0] - 2 * inset[0])
    z = lo[2] + inset[2] + fz.ravel() * (hi[2] - lo[2] - 2 * inset[2])
    spots = jnp.stack([jnp.tile(x, L), jnp.repeat(levels, G), jnp.tile(z, L)], -1)      # [GL,3]
    real = jnp.repeat(fits.at[0].set(True), G)
    others = (state.obj_parent == recep) & state.obj_active & (jnp.arange(sc.obj_type.shape[0]) != obj)
    gap = jnp.abs(spots[:, None, :] - state.obj_pos[None, :, :])
    d = jnp.linalg.norm(gap[..., jnp.array([0, 2])], axis=-1)
    d = jnp.where(gap[..., 1] < 0.1, d, 1e3)                           # another shelf is free
    d = jnp.min(jnp.where(others[None, :], d, 1e3), axis=1)               # [GL]
    proj = geometry.projection_matrix(state.agent_xz[0], state.agent_xz[1], state.yaw,
                                      state.horizon, cfg.resolution, cfg.fov_deg, cfg.camera_height)
    rel = spots - jnp.stack([0.0, sc.floor_y, 0.0])
    uv, in_view = geometry.project(rel, proj, cfg.resolution)
    px = jnp.clip((uv * cfg.resolution).astype(jnp.int32), 0, cfg.resolution - 1)
    seen = in_view & (instance[px[:, 1], px[:, 0]] == recep)
    reach = jnp.linalg.norm(spots[:, jnp.array([0, 2])] - state.agent_xz[None, :], axis=-1)
    seen = seen & (reach < cfg.visibility_distance)
    body = jnp.stack([state.agent_xz[0], AGENT_BODY_HEIGHT, state.agent_xz[1]])
    near = jnp.linalg.norm(rel - body[None, :], axis=-1) - 100.0 * seen
    score = jnp.where(d > 0.12, 1e3 - near, d)
    return spots[jnp.argmax(jnp.where(real, score, -1e9))]


def _move_with_contents(state: WorldState, obj: jax.Array, new_pos: jax.Array) -> jax.Array:
    """obj_pos after moving `obj` (and everything inside or on it) to `new_pos`."""
    delta = new_pos - state.obj_pos[obj]
    carried = descendants(state, obj) | (jnp.arange(state.obj_pos.shape[0]) == obj)
    return state.obj_pos + jnp.where(carried[:, None], delta[None, :], 0.0)


def _first_failure(checks) -> jax.Array:
    """The first error whose condition holds, else Error.OK."""
    code = jnp.int32(Error.OK)
    for cond, e in reversed(checks):
        code = jnp.where(cond, e, code)
    return code


def apply_action(state: WorldState, action: jax.Array, mask: jax.Array, instance: jax.Array,
                 cfg: SimConfig) -> tuple[WorldState, jax.Array, jax.Array]:
    """One ALFRED step. Returns (new state, success, error id: an `Error`)."""
    if mask.shape != instance.shape:
        raise ValueError(f"mask shape {mask.shape} does not match the frame {instance.shape}")
    tb = _tables()
    sc = state.scene
    n = sc.obj_type.shape[0]
    idx = jnp.arange(n)
    action = jnp.asarray(action, jnp.int32)
    types = sc.obj_type

    # -- navigation -------------------------------------------------------------------
    head = _HEADING[(state.yaw // 90) % 4]
    cell = cell_of(sc, state.agent_xz, cfg.cell) + head
    g = sc.nav.shape[0]
    inside = jnp.all((cell >= 0) & (cell < g))
    can_move = inside & sc.nav[jnp.clip(cell[0], 0, g - 1), jnp.clip(cell[1], 0, g - 1)]
    moved_xz = state.agent_xz + head.astype(jnp.float32) * cfg.cell
    up_ok = state.horizon - 15 >= cfg.horizon_min
    down_ok = state.horizon + 15 <= cfg.horizon_max

    # -- interaction target -----------------------------------------------------------
    tgt, found = resolve_mask(state, mask, instance)
    near = object_distance(state, tgt, cfg.camera_height) <= cfg.visibility_distance
    ttype = types[tgt]
    held = state.held
    has_held = held >= 0
    htype = types[jnp.maximum(held, 0)]
    is_open = state.obj_open[tgt]
    is_on = state.obj_on[tgt]

    base = [(~found, Error.BAD_MASK), (~near, Error.FAR)]
    openable, toggleable = tb["openable"][ttype], tb["toggleable"][ttype]
    checks = {      # each action's failures in the order THOR checks them; absent: cannot fail
        Action.MOVE: [(~can_move, Error.BLOCKED)],
        Action.LOOK_UP: [(~up_ok, Error.LOOK_UP)],
        Action.LOOK_DOWN: [(~down_ok, Error.LOOK_DOWN)],
        Action.PICKUP: base + [(~tb["pickupable"][ttype], Error.NOT_PICKUP),
                               (has_held, Error.HAND_FULL)],
        Action.PUT: [(~has_held, Error.HAND_EMPTY)] + base + [
            (~tb["receptacle"][ttype], Error.NOT_RECEP),
            (~tb["can_put"][ttype, htype], Error.INCOMPATIBLE),
            (openable & ~is_open, Error.RECEP_CLOSED)],
        Action.OPEN: base + [(~openable, Error.NOT_OPENABLE), (is_open, Error.ALREADY_OPEN)],
        Action.CLOSE: base + [(~openable, Error.NOT_OPENABLE), (~is_open, Error.ALREADY_CLOSED)],
        Action.TOGGLE_ON: base + [(~toggleable, Error.NOT_TOGGLE), (is_on, Error.ALREADY_ON)],
        Action.TOGGLE_OFF: base + [(~toggleable, Error.NOT_TOGGLE), (~is_on, Error.ALREADY_OFF)],
        Action.SLICE: base + [(~tb["sliceable"][ttype], Error.NOT_SLICEABLE),
                              (state.obj_sliced[tgt], Error.ALREADY_SLICED),
                              (~(has_held & tb["knife"][htype]), Error.NO_KNIFE)],
    }
    errs = jnp.stack([_first_failure(checks.get(a, [])) for a in Action])
    known = (action >= 0) & (action < len(Action))
    error = jnp.where(state.done, Error.DONE,
                      jnp.where(known, errs[jnp.clip(action, 0, len(Action) - 1)], Error.UNKNOWN))
    ok = error == Error.OK

    def when(a, new, old):
        """Take `new` if the chosen action is `a` and it succeeded."""
        return jnp.where(ok & (action == a), new, old)

    one = idx == tgt
    contents = descendants(state, tgt)

    # pickup / put
    placed = _placement(state, tgt, jnp.maximum(held, 0), instance, cfg)
    put_pos = _move_with_contents(state, jnp.maximum(held, 0), placed)
    obj_pos = when(Action.PUT, put_pos, state.obj_pos)
    held_mask = idx == held
    obj_parent = when(Action.PICKUP, jnp.where(one, -1, state.obj_parent), state.obj_parent)
    obj_parent = when(Action.PUT, jnp.where(held_mask, tgt, obj_parent), obj_parent)
    new_held = when(Action.PICKUP, tgt, when(Action.PUT, jnp.int32(-1), held))

    # open / close, cool on closing a fridge
    obj_open = when(Action.OPEN, state.obj_open | one, state.obj_open)
    obj_open = when(Action.CLOSE, obj_open & ~one, obj_open)
    cooled = when(Action.CLOSE, state.cooled | (contents & (ttype == cat.TYPE_ID["Fridge"])),
                  state.cooled)

    # toggles, heat in a microwave, clean under a faucet
    obj_on = when(Action.TOGGLE_ON, state.obj_on | one, state.obj_on)
    obj_on = when(Action.TOGGLE_OFF, obj_on & ~one, obj_on)
    heated = when(Action.TOGGLE_ON,
                  state.heated | (contents & (ttype == cat.TYPE_ID["Microwave"])), state.heated)
    basin = sc.basin_of[tgt]
    washed = descendants(state, basin) & (basin >= 0) & (ttype == cat.TYPE_ID["Faucet"])
    cleaned = when(Action.TOGGLE_ON, state.cleaned | washed, state.cleaned)
    obj_dirty = when(Action.TOGGLE_ON, state.obj_dirty & ~washed, state.obj_dirty)

    # slicing: the whole goes away, its slice slots appear where it was
    slices = sc.slice_of == tgt
    slice_pos = state.obj_pos[tgt] + (sc.obj_pos0 - sc.obj_pos0[tgt])
    obj_active = when(Action.SLICE, (state.obj_active & ~one) | slices, state.obj_active)
    obj_sliced = when(Action.SLICE, state.obj_sliced | one, state.obj_sliced)
    obj_pos = when(Action.SLICE, jnp.where(slices[:, None], slice_pos, obj_pos), obj_pos)
    obj_parent = when(Action.SLICE, jnp.where(slices, state.obj_parent[tgt], obj_parent),
                      obj_parent)

    # navigation updates
    agent_xz = when(Action.MOVE, moved_xz, state.agent_xz)
    yaw = when(Action.ROT_L, (state.yaw + 270) % 360,
               when(Action.ROT_R, (state.yaw + 90) % 360, state.yaw))
    horizon = when(Action.LOOK_UP, state.horizon - 15,
                   when(Action.LOOK_DOWN, state.horizon + 15, state.horizon))

    counted = ~state.done & (action != Action.STOP)
    t = state.t + counted.astype(jnp.int32)
    fails = state.fails + (counted & ~ok).astype(jnp.int32)
    done = (state.done | (ok & (action == Action.STOP)) | (t >= cfg.max_steps)
            | (fails >= cfg.max_fails))
    new = state.replace(
        obj_pos=obj_pos, obj_active=obj_active, obj_parent=obj_parent, obj_open=obj_open,
        obj_on=obj_on, obj_sliced=obj_sliced, obj_dirty=obj_dirty, heated=heated, cooled=cooled,
        cleaned=cleaned, held=new_held, agent_xz=agent_xz, yaw=yaw, horizon=horizon,
        t=t, fails=fails, done=done,
    )
    return new, ok, error

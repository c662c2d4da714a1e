"""ALFRED's 13 actions as one pure, branch-free, vmappable function.

`apply_action(state, action, mask, instance, cfg)` computes every action's outcome and selects
the chosen one with masks (under `vmap`, `lax.switch` would run every branch anyway). The mask
of an interaction is resolved as ALFRED's `va_interact` does: IoU of the mask against each
instance in the current view's instance image, the held object and non-interactable objects
left out, the top-IoU object taken, and it must lie within the 1.5 m visibility distance.

Failures follow ALFRED: the state is unchanged, `success` is False and `error` indexes `ERRORS`;
every action but Stop counts as a step; 10 failures or 1000 steps end the episode.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from escape_jax import categories as cat, geometry
from escape_jax.config import SimConfig
from escape_jax.sim.state import NO_SHELF, WorldState, cell_of

ACTIONS = (
    "MoveAhead_25", "RotateLeft_90", "RotateRight_90", "LookUp_15", "LookDown_15",
    "PickupObject", "PutObject", "OpenObject", "CloseObject",
    "ToggleObjectOn", "ToggleObjectOff", "SliceObject", "Stop",
)
ACTION_ID = {name: i for i, name in enumerate(ACTIONS)}
(MOVE, ROT_L, ROT_R, LOOK_UP, LOOK_DOWN, PICKUP, PUT, OPEN, CLOSE, TOGGLE_ON, TOGGLE_OFF,
 SLICE, STOP) = range(len(ACTIONS))
INTERACTIVE = frozenset(range(PICKUP, STOP))

ERRORS = (
    "",
    "the episode is over",
    "MoveAhead blocked: the cell ahead is not navigable",
    "cannot look up further than -30 degrees",
    "cannot look down further than 60 degrees",
    "Bad interact mask: no interactable object under the mask",
    "the target is farther than the 1.5 m visibility distance",
    "the target cannot be picked up",
    "the hand already holds an object",
    "nothing in hand to put",
    "the target is not a receptacle",
    "the receptacle does not accept this object type",
    "the receptacle is closed",
    "the target cannot be opened",
    "the target is already open",
    "the target is already closed",
    "the target cannot be toggled",
    "the target is already on",
    "the target is already off",
    "the target cannot be sliced",
    "the target is already sliced",
    "slicing needs a Knife or ButterKnife in hand",
    "unknown action",
)
E = {msg: i for i, msg in enumerate(ERRORS)}
(E_OK, E_DONE, E_BLOCKED, E_LOOK_UP, E_LOOK_DOWN, E_BAD_MASK, E_FAR, E_NOT_PICKUP, E_HAND_FULL,
 E_HAND_EMPTY, E_NOT_RECEP, E_INCOMPATIBLE, E_RECEP_CLOSED, E_NOT_OPENABLE, E_ALREADY_OPEN,
 E_ALREADY_CLOSED, E_NOT_TOGGLE, E_ALREADY_ON, E_ALREADY_OFF, E_NOT_SLICEABLE,
 E_ALREADY_SLICED, E_NO_KNIFE, E_UNKNOWN) = range(len(ERRORS))

_HEADING = jnp.array([[0, 1], [1, 0], [0, -1], [-1, 0]], jnp.int32)  # (dx, dz) for yaw/90
_INTERACTABLE_KEYS = ("pickupable", "receptacle", "openable", "toggleable", "sliceable")


def _tables():
    t = cat.type_tables()
    out = {k: jnp.asarray(v) for k, v in t.items()}
    out["interactable"] = jnp.asarray(
        sum(t[k].astype(int) for k in _INTERACTABLE_KEYS) > 0)
    return out


def target_mask(instance: jax.Array, obj: jax.Array | int) -> jax.Array:
    """The true mask of object `obj` in an instance image (replay and expert use it)."""
    return instance == obj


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


def apply_action(state: WorldState, action: jax.Array, mask: jax.Array, instance: jax.Array,
                 cfg: SimConfig) -> tuple[WorldState, jax.Array, jax.Array]:
    """One ALFRED step. Returns (new state, success, error index into ERRORS)."""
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

    def err(*pairs):
        """First error whose condition holds, else E_OK."""
        code = jnp.int32(E_OK)
        for cond, e in reversed(pairs):
            code = jnp.where(cond, e, code)
        return code

    base = [(~found, E_BAD_MASK), (~near, E_FAR)]
    errs = jnp.stack([
        err((~can_move, E_BLOCKED)),
        jnp.int32(E_OK), jnp.int32(E_OK),
        err((~up_ok, E_LOOK_UP)),
        err((~down_ok, E_LOOK_DOWN)),
        err(*base, (~tb["pickupable"][ttype], E_NOT_PICKUP), (has_held, E_HAND_FULL)),
        err((~has_held, E_HAND_EMPTY), *base, (~tb["receptacle"][ttype], E_NOT_RECEP),
            (~tb["can_put"][ttype, htype], E_INCOMPATIBLE),
            (tb["openable"][ttype] & ~is_open, E_RECEP_CLOSED)),
        err(*base, (~tb["openable"][ttype], E_NOT_OPENABLE), (is_open, E_ALREADY_OPEN)),
        err(*base, (~tb["openable"][ttype], E_NOT_OPENABLE), (~is_open, E_ALREADY_CLOSED)),
        err(*base, (~tb["toggleable"][ttype], E_NOT_TOGGLE), (is_on, E_ALREADY_ON)),
        err(*base, (~tb["toggleable"][ttype], E_NOT_TOGGLE), (~is_on, E_ALREADY_OFF)),
        err(*base, (~tb["sliceable"][ttype], E_NOT_SLICEABLE),
            (state.obj_sliced[tgt], E_ALREADY_SLICED),
            (~(has_held & tb["knife"][htype]), E_NO_KNIFE)),
        jnp.int32(E_OK),
    ])
    known = (action >= 0) & (action < len(ACTIONS))
    error = jnp.where(state.done, E_DONE,
                      jnp.where(known, errs[jnp.clip(action, 0, len(ACTIONS) - 1)], E_UNKNOWN))
    ok = error == E_OK

    def when(a, new, old):
        """Take `new` if the chosen action is `a` and it succeeded."""
        return jnp.where(ok & (action == a), new, old)

    one = idx == tgt
    contents = descendants(state, tgt)

    # pickup / put
    placed = _placement(state, tgt, jnp.maximum(held, 0), instance, cfg)
    put_pos = _move_with_contents(state, jnp.maximum(held, 0), placed)
    obj_pos = when(PUT, put_pos, state.obj_pos)
    held_mask = idx == held
    obj_parent = when(PICKUP, jnp.where(one, -1, state.obj_parent), state.obj_parent)
    obj_parent = when(PUT, jnp.where(held_mask, tgt, obj_parent), obj_parent)
    new_held = when(PICKUP, tgt, when(PUT, jnp.int32(-1), held))

    # open / close, cool on closing a fridge
    obj_open = when(OPEN, state.obj_open | one, state.obj_open)
    obj_open = when(CLOSE, obj_open & ~one, obj_open)
    cooled = when(CLOSE, state.cooled | (contents & (ttype == cat.TYPE_ID["Fridge"])), state.cooled)

    # toggles, heat in a microwave, clean under a faucet
    obj_on = when(TOGGLE_ON, state.obj_on | one, state.obj_on)
    obj_on = when(TOGGLE_OFF, obj_on & ~one, obj_on)
    heated = when(TOGGLE_ON, state.heated | (contents & (ttype == cat.TYPE_ID["Microwave"])),
                  state.heated)
    basin = sc.basin_of[tgt]
    washed = descendants(state, basin) & (basin >= 0) & (ttype == cat.TYPE_ID["Faucet"])
    cleaned = when(TOGGLE_ON, state.cleaned | washed, state.cleaned)
    obj_dirty = when(TOGGLE_ON, state.obj_dirty & ~washed, state.obj_dirty)

    # slicing: the whole goes away, its slice slots appear where it was
    slices = sc.slice_of == tgt
    slice_pos = state.obj_pos[tgt] + (sc.obj_pos0 - sc.obj_pos0[tgt])
    obj_active = when(SLICE, (state.obj_active & ~one) | slices, state.obj_active)
    obj_sliced = when(SLICE, state.obj_sliced | one, state.obj_sliced)
    obj_pos = when(SLICE, jnp.where(slices[:, None], slice_pos, obj_pos), obj_pos)
    obj_parent = when(SLICE, jnp.where(slices, state.obj_parent[tgt], obj_parent), obj_parent)

    # navigation updates
    agent_xz = when(MOVE, moved_xz, state.agent_xz)
    yaw = when(ROT_L, (state.yaw + 270) % 360, when(ROT_R, (state.yaw + 90) % 360, state.yaw))
    horizon = when(LOOK_UP, state.horizon - 15, when(LOOK_DOWN, state.horizon + 15, state.horizon))

    counted = ~state.done & (action != STOP)
    t = state.t + counted.astype(jnp.int32)
    fails = state.fails + (counted & ~ok).astype(jnp.int32)
    done = state.done | (ok & (action == STOP)) | (t >= cfg.max_steps) | (fails >= cfg.max_fails)
    new = state.replace(
        obj_pos=obj_pos, obj_active=obj_active, obj_parent=obj_parent, obj_open=obj_open,
        obj_on=obj_on, obj_sliced=obj_sliced, obj_dirty=obj_dirty, heated=heated, cooled=cooled,
        cleaned=cleaned, held=new_held, agent_xz=agent_xz, yaw=yaw, horizon=horizon,
        t=t, fails=fails, done=done,
    )
    return new, ok, error

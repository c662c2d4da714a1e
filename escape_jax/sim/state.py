"""The simulator's pytrees: a scene's fixed geometry and an episode's changing world state.

A scene is a fixed-capacity set of axis-aligned boxes (primitives), each owned by an object
instance. Boxes are stored at their owner's *initial* pose; when an object moves, its boxes are
translated by `obj_pos - scene.obj_pos0`. All arrays have static shapes (see `SimConfig`), with
`*_valid` masks for unused slots, so states of different scenes stack and `vmap`.

Box kinds:
  SOLID        always drawn while its owner is drawn.
  OPEN_ONLY    drawn only while its owner is open (a swung door, a pulled-out drawer front).
  CLOSED_ONLY  drawn only while its owner is closed.
A box with `open_face >= 0` is hollow on that face while its owner is open: a ray entering
through that face sees the interior (the far side of the box) and whatever is inside.
Face index: 0 -x, 1 +x, 2 -y, 3 +y, 4 -z, 5 +z.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from escape_jax.config import CELL

SOLID, OPEN_ONLY, CLOSED_ONLY = 0, 1, 2
NUM_TEXTURES = 8  # texture/pattern ids understood by the renderer
MAX_SHELVES = 3   # shelves per receptacle above its floor (Scene.shelf_y)
NO_SHELF = -1e3   # an unused shelf slot


def no_shelves(n: int) -> np.ndarray:
    """f32[n, MAX_SHELVES] shelf table of `n` objects without shelves."""
    return np.full((n, MAX_SHELVES), NO_SHELF, np.float32)


@struct.dataclass
class Scene:
    """Fixed geometry and object table of one scene. P boxes, O objects, G x G grid."""

    # primitives
    box_lo: jax.Array          # f32[P,3] world min corner at the owner's initial pose
    box_hi: jax.Array          # f32[P,3]
    box_obj: jax.Array         # i32[P]   owner object index (0 for unused boxes)
    box_kind: jax.Array        # i32[P]   SOLID / OPEN_ONLY / CLOSED_ONLY
    box_open_face: jax.Array   # i32[P]   face that is hollow while the owner is open, or -1
    box_color: jax.Array       # f32[P,3] base albedo in [0,1] (class colour with instance jitter)
    box_tex: jax.Array         # i32[P]   pattern id in [0, NUM_TEXTURES)
    box_tex_scale: jax.Array   # f32[P]   pattern frequency (cycles per metre)
    box_valid: jax.Array       # bool[P]
    # objects
    obj_type: jax.Array        # i32[O]   index into categories.SIM_TYPES
    obj_valid: jax.Array       # bool[O]  slot in use (slice slots are valid but start inactive)
    obj_pos0: jax.Array        # f32[O,3] initial anchor (bottom centre)
    obj_half: jax.Array        # f32[O,3] half extents of the object's bounding box
    surf_lo: jax.Array         # f32[O,3] placement region of a receptacle (y = surface height)
    surf_hi: jax.Array         # f32[O,3]
    slice_of: jax.Array        # i32[O]   for a slice slot: the whole object it comes from, else -1
    basin_of: jax.Array        # i32[O]   for a faucet: the basin it washes, else -1
    shelf_y: jax.Array         # f32[O,S] world heights of a receptacle's shelves, ascending (NO_SHELF: none)
    # navigation and look
    nav: jax.Array             # bool[G,G] navigable cells, indexed [ix, iz]
    grid_origin: jax.Array     # f32[2]   world (x, z) of cell (0, 0)'s centre
    floor_y: jax.Array         # f32[]    floor height
    light_dir: jax.Array       # f32[3]   unit vector towards the key light
    light_tint: jax.Array      # f32[3]   per-scene light colour
    ambient: jax.Array         # f32[]    ambient light level


@struct.dataclass
class WorldState:
    """Everything that changes during an episode, plus the scene it happens in."""

    scene: Scene
    obj_pos: jax.Array         # f32[O,3] current anchor
    obj_active: jax.Array      # bool[O]  exists now (a sliced whole is gone, its slices appear)
    obj_parent: jax.Array      # i32[O]   receptacle the object is in or on, or -1
    obj_open: jax.Array        # bool[O]
    obj_on: jax.Array          # bool[O]  toggled on
    obj_sliced: jax.Array      # bool[O]  this whole object has been sliced
    obj_dirty: jax.Array       # bool[O]
    heated: jax.Array          # bool[O]  ALFRED's env.heated_objects
    cooled: jax.Array          # bool[O]  env.cooled_objects
    cleaned: jax.Array         # bool[O]  env.cleaned_objects
    held: jax.Array            # i32[]    object in the hand, or -1
    agent_xz: jax.Array        # f32[2]   world position on the 0.25 m grid
    yaw: jax.Array             # i32[]    degrees, one of 0, 90, 180, 270 (0 faces +z, 90 faces +x)
    horizon: jax.Array         # i32[]    degrees, positive looks down, -30..60
    t: jax.Array               # i32[]    steps taken (failed ones included)
    fails: jax.Array           # i32[]    failed actions so far
    done: jax.Array            # bool[]   Stop, 1000 steps or 10 failures


@struct.dataclass
class Camera:
    """A pinhole camera pose: position, yaw and horizon (degrees, ALFRED conventions)."""

    pos: jax.Array             # f32[3]
    yaw: jax.Array             # f32[]
    horizon: jax.Array         # f32[]


@struct.dataclass
class Primitives:
    """The boxes as they are to be drawn now: current position and which are shown."""

    lo: jax.Array              # f32[P,3]
    hi: jax.Array              # f32[P,3]
    obj: jax.Array             # i32[P]
    shown: jax.Array           # bool[P]
    hollow_face: jax.Array     # i32[P] face hollow right now, or -1
    color: jax.Array           # f32[P,3]
    tex: jax.Array             # i32[P]
    tex_scale: jax.Array       # f32[P]


def initial_state(scene: Scene, agent_xz, yaw, horizon) -> WorldState:
    """A fresh episode in `scene`: every valid non-slice object active, closed, off, clean."""
    o = scene.obj_type.shape[0]
    false = jnp.zeros(o, bool)
    return WorldState(
        scene=scene,
        obj_pos=scene.obj_pos0,
        obj_active=scene.obj_valid & (scene.slice_of < 0),
        obj_parent=jnp.full(o, -1, jnp.int32),
        obj_open=false, obj_on=false, obj_sliced=false, obj_dirty=false,
        heated=false, cooled=false, cleaned=false,
        held=jnp.int32(-1),
        agent_xz=jnp.asarray(agent_xz, jnp.float32),
        yaw=jnp.asarray(yaw, jnp.int32) % 360,
        horizon=jnp.asarray(horizon, jnp.int32),
        t=jnp.int32(0), fails=jnp.int32(0), done=jnp.bool_(False),
    )


def enclosed(state: WorldState) -> jax.Array:
    """bool[O]: the object is shut away: some ancestor (up to three levels) is a closed
    openable, or is the held object (a bowl's contents travel hidden with the bowl)."""
    from escape_jax.categories import type_tables  # local: keeps import order simple

    openable = jnp.asarray(type_tables()["openable"])[state.scene.obj_type]
    idx = jnp.arange(state.obj_active.shape[0])
    hides = (openable & ~state.obj_open) | (idx == state.held)
    hidden = jnp.zeros_like(state.obj_active)
    parent = state.obj_parent
    for _ in range(3):
        valid = parent >= 0
        p = jnp.maximum(parent, 0)
        hidden = hidden | (valid & hides[p])
        parent = jnp.where(valid, state.obj_parent[p], -1)
    return hidden


def drawn_objects(state: WorldState) -> jax.Array:
    """bool[O]: objects that can appear in a frame (active, not held, not shut away)."""
    idx = jnp.arange(state.obj_active.shape[0])
    return state.obj_active & (idx != state.held) & ~enclosed(state)


def primitives(state: WorldState) -> Primitives:
    """Resolve the scene's boxes against the world state: positions, visibility, hollowness."""
    sc = state.scene
    owner = sc.box_obj
    offset = (state.obj_pos - sc.obj_pos0)[owner]
    is_open = state.obj_open[owner]
    kind_ok = jnp.where(sc.box_kind == OPEN_ONLY, is_open,
                        jnp.where(sc.box_kind == CLOSED_ONLY, ~is_open, True))
    shown = sc.box_valid & drawn_objects(state)[owner] & kind_ok
    return Primitives(
        lo=sc.box_lo + offset, hi=sc.box_hi + offset, obj=owner, shown=shown,
        hollow_face=jnp.where(is_open, sc.box_open_face, -1),
        color=sc.box_color, tex=sc.box_tex, tex_scale=sc.box_tex_scale,
    )


def camera(state: WorldState, camera_height: float) -> Camera:
    """The agent's camera: `camera_height` metres above the floor at the agent's cell."""
    pos = jnp.stack([state.agent_xz[0], state.scene.floor_y + camera_height, state.agent_xz[1]])
    return Camera(pos=pos, yaw=state.yaw.astype(jnp.float32),
                  horizon=state.horizon.astype(jnp.float32))


def cell_of(scene: Scene, xz: jax.Array, cell: float = CELL) -> jax.Array:
    """i32[2]: the navigation-grid cell (ix, iz) of a world (x, z)."""
    return jnp.round((xz - scene.grid_origin) / cell).astype(jnp.int32)

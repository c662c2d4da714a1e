"""Training labels for each frame (training only: the agent never sees them at test time).

* Image labels are the renderer's semantic and instance images and depth.
* The semantic map label is the paper's cumulative bird's-eye target: a G x G x 87 multi-hot
  grid holding every class observed from the first step to this one. Each rendered pixel is
  lifted to the world with its true depth and lands in a memory cell (grid of
  `escape_jax.geometry`: cell (G//2, G//2) centred on the episode's start). Floor is kept only
  where nothing else has been seen in the cell, so "navigable" = only Floor on.
* The monitor label is the paper's "manipulable" vector (section 3.3): per class, whether some
  visible instance of it is semantically manipulable (pickupable, a receptacle, openable,
  toggleable or sliceable, and not the held object) and within the 1.5 m operational range,
  whatever the current subgoal is, so that the monitor fires while the agent walks past a
  target (its purpose: preempting the plan). Until 2026-12-15 it was the classes on which the
  current subgoal's own action would succeed, all False while walking; records of that kind
  are refused by `records.read_record`.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from escape_jax import categories as cat
from escape_jax import geometry
from escape_jax.config import CELL, SimConfig
from escape_jax.sim import actions as act
from escape_jax.sim.state import WorldState


def update_map(map_label: jax.Array, semantic: jax.Array, instance: jax.Array,
               depth: jax.Array, state: WorldState, origin_xz: jax.Array,
               cfg: SimConfig, cell: float = CELL) -> jax.Array:
    """The cumulative map label after observing one more frame (bool[G,G,87])."""
    return update_map_at(map_label, semantic, instance, depth, state.agent_xz, state.yaw,
                         state.horizon, origin_xz, cfg, cell)


def update_map_at(map_label: jax.Array, semantic: jax.Array, instance: jax.Array,
                  depth: jax.Array, xz, yaw, horizon, origin_xz: jax.Array,
                  cfg: SimConfig, cell: float = CELL) -> jax.Array:
    """`update_map` from a camera pose given as numbers: the agent's oracle perception lifts
    the true depth with its own dead-reckoned pose in its own start frame."""
    seen = frame_cells(map_label.shape[0], semantic, instance, depth, xz, yaw, horizon,
                       origin_xz, cfg, cell)
    return floor_where_alone(map_label | seen)


def frame_cells(grid: int, semantic: jax.Array, instance: jax.Array, depth: jax.Array, xz, yaw,
                horizon, origin_xz: jax.Array, cfg: SimConfig, cell: float = CELL) -> jax.Array:
    """bool[G,G,87]: the (cell, class) pairs one frame's pixels of instance >= 0 land in, lifted
    with `depth` from the camera pose given as numbers (before Floor's rule)."""
    cells, on = geometry.pixel_cells(depth, xz, yaw, horizon, cfg.fov_deg, cfg.camera_height,
                                     grid, cell, origin_xz)
    ok = (instance >= 0) & on
    flat = (cells * cat.NUM_CLASSES + semantic).reshape(-1)
    seen = jnp.zeros(grid * grid * cat.NUM_CLASSES, bool).at[flat].max(ok.reshape(-1))
    return seen.reshape(grid, grid, cat.NUM_CLASSES)


def floor_where_alone(m: jax.Array) -> jax.Array:
    """`m` (bool[..., 87]) with Floor kept only where no other class is on: "navigable" =
    only Floor."""
    others = jnp.any(m.at[..., cat.FLOOR_CLASS].set(False), -1)
    return m.at[..., cat.FLOOR_CLASS].set(m[..., cat.FLOOR_CLASS] & ~others)


def monitor_label(state: WorldState, instance: jax.Array, cfg: SimConfig,
                  max_objects: int = 16) -> jax.Array:
    """bool[87]: classes with a visible instance that is manipulable within operational range.

    Each of the `max_objects` largest objects in view must be one an interaction may target
    (`actions.interactable_now`: its true mask would resolve to it) and within the visibility
    distance (a smaller one is too far or too small to matter in practice).
    """
    n = state.obj_active.shape[0]
    counts = act.pixel_counts(instance, n)
    k = min(max_objects, n)
    top_counts, cand = jax.lax.top_k(counts, k)

    near = jax.vmap(lambda o: act.object_distance(state, o, cfg.camera_height))(cand)
    ok = act.interactable_now(state)[cand] & (near <= cfg.visibility_distance) & (top_counts > 0)
    cls = jnp.asarray(cat.type_tables()["class_of"])[state.scene.obj_type[cand]]
    return jnp.zeros(cat.NUM_CLASSES, bool).at[cls].max(ok)

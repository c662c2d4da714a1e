"""The mapping step: an explicit memory pytree updated by a pure, jitted function.

Poses are ABSOLUTE world poses (x, z, yaw, horizon) in the simulator's conventions
(geometry.py); the memory stores the world (x, z) its grid is centred on (`origin`, the
episode's start), so the same call serves the simulator (absolute poses) and an agent that
integrates its own actions from (0, 0) (origin 0 = relative poses). The memory grid is
allocentric: cell [ix, iz] stays at the same world place for the whole episode.

Shapes for one episode (vmap adds a leading batch axis to every leaf):
  Observation.rgb   u8|f32[H, W, 3] (any square size; resized to cfg.image_size)
  Observation.pose  f32[4]          (x, z, yaw_deg, horizon_deg)
  Memory.features   f32[G, G, C]    indexed [ix, iz]
  outputs.map_logits f32[G, G, 87]; outputs.feat2d f32[S/8, S/8, mask_dim] (S/4 with fine_masks);
  outputs.visible   bool[G, G]      (some pillar anchor of the cell is in view)
"""

from __future__ import annotations

import functools
from typing import Any

import jax
import jax.numpy as jnp
from flax import struct

from escape_jax.model.config import MappingConfig
from escape_jax.model.esm import (EpisodicSpatialMemory, camera_distance, cell_geometry,
                                  cell_projection, lift_probes, normalise_frame)
from escape_jax.model.heads import upsample
from escape_jax.model.lift import evidence_channels

Params = Any


@struct.dataclass
class Memory:
    """The episodic spatial memory M_t of one episode; `cfg` is static (not a leaf)."""

    features: jax.Array          # f32[G, G, C]
    origin: jax.Array            # f32[2] world (x, z) of cell (G//2, G//2)'s centre
    t: jax.Array                 # i32[]  frames seen
    cfg: MappingConfig = struct.field(pytree_node=False)
    evidence: jax.Array | None = None   # f32[G, G, 87 (+1)] lifted class evidence so far
                                        # (`lift`; model/lift.py)


@struct.dataclass
class Observation:
    rgb: jax.Array               # u8|f32[H, W, 3]
    pose: jax.Array              # f32[4] world (x, z, yaw_deg, horizon_deg)


@struct.dataclass
class MappingOutputs:
    map_logits: jax.Array        # f32[G, G, 87]
    feat2d: jax.Array            # f32[h, w, mask_dim] 2D object features (stride 8 or 4)
    visible: jax.Array           # bool[G, G]
    depth_logits: jax.Array | None = None   # f32[h, w, bins] with a depth head (training)


def observation(rgb, x, z, yaw, horizon) -> Observation:
    """An Observation from a frame and a pose given as four numbers."""
    return Observation(rgb=jnp.asarray(rgb),
                       pose=jnp.asarray([x, z, yaw, horizon], jnp.float32))


def _dummy_inputs(cfg: MappingConfig):
    s, n = cfg.image_size, cfg.num_cells
    uv, valid = cell_projection(cfg, jnp.zeros(4), jnp.zeros(2))
    geometry = cell_geometry(cfg, jnp.zeros(4), jnp.zeros(2))
    return (jnp.zeros((s, s, 3)), uv, valid, jnp.zeros((n, cfg.embed_dim)), jnp.zeros(n),
            *geometry, jnp.zeros((n, evidence_channels(cfg))))


def init_params(seed: int, cfg: MappingConfig) -> Params:
    """All variables of the network for `cfg` (a dict with one 'params' collection).

    Same seed, same parameters. Jitted with an 'rbg' key: eager flax init dispatches op by
    op, and threefry keys for a few hundred parameters compile ~5x slower (measured: 19 s vs
    4 s for the tiny preset on this CPU).
    """
    if not isinstance(seed, int):
        raise TypeError(f"seed must be a Python int, got {type(seed).__name__}")
    return _init_fn(cfg)(jax.random.key(seed, impl="rbg"))


@functools.lru_cache(maxsize=16)
def _init_fn(cfg: MappingConfig):
    """The jitted initialiser of one config, compiled once per config."""
    def init(key):
        return EpisodicSpatialMemory(cfg).init(key, *_dummy_inputs(cfg),
                                               method=EpisodicSpatialMemory.init_all)
    return jax.jit(init)


def init_memory(params: Params, cfg: MappingConfig, origin=(0.0, 0.0)) -> Memory:
    """M_{-1} of a new episode centred on world (x, z) `origin`: the learned memory queries."""
    feats = EpisodicSpatialMemory(cfg).apply(params, method=EpisodicSpatialMemory.initial_memory)
    g = cfg.grid_size
    evidence = jnp.zeros((g, g, evidence_channels(cfg))) if cfg.lift else None
    return Memory(features=feats.reshape(g, g, cfg.embed_dim),
                  origin=jnp.asarray(origin, jnp.float32).reshape(2), t=jnp.int32(0), cfg=cfg,
                  evidence=evidence)


def _check_obs(memory: Memory, obs: Observation):
    rgb, pose = obs.rgb, obs.pose
    if rgb.ndim != 3 or rgb.shape[-1] != 3 or rgb.shape[0] != rgb.shape[1]:
        raise ValueError(f"frame must be a square HxWx3 image, got shape {rgb.shape}")
    if pose.shape != (4,):
        raise ValueError(f"pose must be f32[4] = (x, z, yaw, horizon), got shape {pose.shape}")
    cfg = memory.cfg
    g, c = cfg.grid_size, cfg.embed_dim
    if memory.features.shape != (g, g, c):
        raise ValueError(f"memory features must be {(g, g, c)} for this config, got "
                         f"{memory.features.shape}")


def _mapping_step(params: Params, memory: Memory, obs: Observation,
                  rng: jax.Array | None = None):
    _check_obs(memory, obs)
    cfg = memory.cfg
    g = cfg.grid_size
    x = normalise_frame(obs.rgb, cfg.image_size)
    pose = obs.pose.astype(jnp.float32)
    uv, valid = cell_projection(cfg, pose, memory.origin)
    dist = camera_distance(cfg, pose, memory.origin)
    geometry = (None, None, None)
    if (cfg.ome_geometry or cfg.depth_weighting or cfg.depth_evidence
            or (cfg.lift and not cfg.lift_splat)):          # the splat reads no probes
        geometry = cell_geometry(cfg, pose, memory.origin)
    prev = memory.features.reshape(g * g, cfg.embed_dim)
    prev_evidence = None if memory.evidence is None else memory.evidence.reshape(g * g, -1)
    lift = (lift_probes(cfg, pose, memory.origin)
            if cfg.lift and (cfg.lift_heights or cfg.lift_columns > 1) else None)
    rngs = None if rng is None else {"dropout": rng}
    camera = (pose, memory.origin) if cfg.lift and cfg.lift_splat else None
    mem, logits, feat2d, hit, depth, evidence = EpisodicSpatialMemory(cfg).apply(
        params, x, uv, valid, prev, dist, rng is None, *geometry, prev_evidence, lift,
        camera, rngs=rngs, method=EpisodicSpatialMemory.step)
    new = memory.replace(features=mem.reshape(g, g, -1), t=memory.t + 1,
                         evidence=None if evidence is None else evidence.reshape(g, g, -1))
    out = MappingOutputs(map_logits=logits.reshape(g, g, -1), feat2d=feat2d,
                         visible=hit.reshape(g, g), depth_logits=depth)
    return new, out


mapping_step = jax.jit(_mapping_step)
mapping_step.__doc__ = """(params, memory, obs, rng=None) -> (memory, outputs); pure and jitted.

One frame into the memory. `rng` switches dropout on (training); None is inference.
vmap over episodes: jax.vmap(mapping_step, in_axes=(None, 0, 0)).
"""


def _grounding(params: Params, memory: Memory, outputs: MappingOutputs, class_ids,
               size: int | None = None) -> jax.Array:
    """(params, memory, outputs, class_ids, size=None) -> mask logits f32[K, size, size];
    jitted. Classes `class_ids` i32[K] in the current frame.

    Uses the memory and map of the SAME step (the pair `mapping_step` returned). `size`
    defaults to the model's input size; pass the simulator's frame size (e.g. 300) to get
    masks at its resolution.
    """
    cfg = memory.cfg
    class_ids = jnp.asarray(class_ids, jnp.int32)
    if class_ids.ndim != 1:
        raise ValueError(f"class_ids must be i32[K], got shape {class_ids.shape}")
    size = cfg.image_size if size is None else int(size)
    g = cfg.grid_size
    logits = EpisodicSpatialMemory(cfg).apply(
        params, memory.features.reshape(g * g, -1), outputs.map_logits.reshape(g * g, -1),
        outputs.feat2d, class_ids, method=EpisodicSpatialMemory.ground)
    return upsample_masks(logits, size)


def upsample_masks(logits: jax.Array, size: int) -> jax.Array:
    """Bilinear resize of mask logits f32[K, h, w] to f32[K, size, size]."""
    return jnp.moveaxis(upsample(jnp.moveaxis(logits, 0, -1), (size, size)), -1, 0)


grounding = jax.jit(_grounding, static_argnames="size")
grounding.__doc__ = _grounding.__doc__


def scan_episode(params: Params, memory: Memory, rgb: jax.Array, poses: jax.Array,
                 rng: jax.Array | None = None):
    """Run `mapping_step` over an episode's frames with `lax.scan`.

    rgb [T, H, W, 3], poses f32[T, 4] -> (final memory, MappingOutputs stacked over T).
    With `rng`, step t uses fold_in(rng, t) for dropout.
    """
    if rgb.ndim != 4 or poses.ndim != 2 or rgb.shape[0] != poses.shape[0]:
        raise ValueError(f"expected frames [T, H, W, 3] and poses [T, 4] with the same T, got "
                         f"{rgb.shape} and {poses.shape}")

    def body(mem, xs):
        frame, pose, t = xs
        key = None if rng is None else jax.random.fold_in(rng, t)
        return _mapping_step(params, mem, Observation(rgb=frame, pose=pose), key)

    return jax.lax.scan(body, memory, (rgb, poses, jnp.arange(rgb.shape[0])))

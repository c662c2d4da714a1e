"""What the agent sees through: every perception source behind one batched signature.

    step(perception_state, frames, poses, last_ok, classes, world) -> (perception_state, View)

B episodes in flight are one batch: `frames` is the simulator's batched `Frame`, `poses`
f32[B, 4] the agent's own dead-reckoned poses (x, z, yaw, horizon) in its start frame (the
memory's origin), `classes` i32[B, K] the map classes whose maps and masks the policy asks for
(-1: none). The jitted part is one function of the whole batch; the View it returns is
transferred to the host once per step and holds only what a policy reads:

  navigable  bool[B, G, G]   Floor is the only class above threshold (paper 3.3)
  obstacle   bool[B, G, G]   some class other than Floor above threshold
  top        u8[B, G, G]     the most likely class of a cell above threshold, 255 for none
  class_map  f32[B, K, G, G] the asked classes' map probabilities
  masks      bool[B, K, H, W] the asked classes' interaction masks at the frame's resolution
  manipulable f32[B, 87]     the monitor's "manipulable here" probabilities
  depth      f16[B, H, W]    the frame's z-depth in metres as the source sees it (predicted by
                             the depth head; the oracle's true one; NaN without a depth head)

Sources (`--perception`):
  escape    ESCAPE itself: `mapping_step` over the Memory pytree, masks from memory-driven
            grounding (upsampled to the frame, logit > 0), the reactive local monitor on the
            frame and the predicted map's egocentric crop; reads the RGB frame only. With
            masks="agree", a grounding mask keeps only the pixels whose likeliest class under
            the 2D class vectors is the asked one (the map can point the query at the wrong
            object; the frame's own classes veto it). With masks="static" (the paper's "w/
            SQ"), the masks come from 87 static learned queries instead of the memory: the
            2D class vectors scoring the frame's features (logit > 0). With mask_cells (escape and gt-masks),
            each asked class's mask, lifted by the depth head's expected depth, marks the
            cells it lies on in class_map (a target in view is a target on the map). With
            target_evidence (a checkpoint with `lift`), class_map also holds the memory's own
            lifted evidence of each asked class (`model.lift.class_evidence`, in [0, 1]) where
            it passes the readout's probability: the readout, fitted per class on the map's
            mean IoU, can keep a class the 2D side sees (an apple, a cup) near 0 everywhere.
            With nav_max (a checkpoint with `lift_share`), navigable, obstacle and top come
            from the same memory read without the share (`unshared_logits`), class_map with.
  gt-masks  as escape, masks from the true semantic image (the paper's "w/ GT masks").
  film      the depth-projection baseline of FILM / CAPEAM / Prompter, which map without a
            learned memory: each frame's predicted 2D semantics (every class's mask from its
            class vector, argmax, lifted where its logit > 0) and predicted depth (the
            expectation of the depth head's bins) lifted into the same grid exactly as the map
            label is built, cumulative (a class stays where it holds the checkpoint's
            `film_share` of the frames that lifted anything into the cell; 0: any frame);
            masks from the same class logits; the monitor as escape. Reads the RGB frame
            only; needs a checkpoint with a depth head and class vectors (`escape train
            film`), so that ESCAPE's memory is compared with the simple mapper on the same
            backbone.
  oracle    the true depth and semantic image lifted into the same grid exactly as the map
            label is built (`sim.labels`), true masks, the true manipulable vector (which
            reads the world state: distances and what may be interacted with). The policy's
            upper bound, never ESCAPE's own row.
`world` (the batched WorldState) is passed to every source; only `oracle` reads it.
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from escape_jax import categories as cat
from escape_jax.config import SimConfig
from escape_jax.errors import UserError

SOURCES = ("escape", "gt-masks", "film", "oracle")
MASK_RULES = ("grounding", "agree", "static")
THRESHOLD = 0.5


@struct.dataclass
class View:
    navigable: Any
    obstacle: Any
    top: Any
    class_map: Any
    masks: Any
    manipulable: Any
    depth: Any

    def lane(self, i: int) -> "View":
        """One episode's view (host arrays)."""
        return jax.tree.map(lambda a: a[i], self)


def _asked_maps(maps, classes):
    """f32[K, G, G]: the asked classes' planes of per-class maps f32[G, G, 87] (0 for -1)."""
    return jnp.moveaxis(maps[..., jnp.maximum(classes, 0)], -1, 0) * (classes >= 0)[:, None, None]


def _walk_layers(probs) -> dict:
    """The View's navigable, obstacle and top layers of map probabilities f32[G, G, 87]."""
    on = probs > THRESHOLD
    floor = on[..., cat.FLOOR_CLASS]
    others = jnp.any(on.at[..., cat.FLOOR_CLASS].set(False), -1)
    best = jnp.argmax(jnp.where(on, probs, -1.0), -1)
    top = jnp.where(jnp.any(on, -1), best, 255).astype(jnp.uint8)
    return {"navigable": floor & ~others, "obstacle": others, "top": top}


def _summary(probs, classes, masks, manip, depth) -> View:
    """One lane's View from its map probabilities f32[G, G, 87], asked classes i32[K], masks
    bool[K, H, W], manipulable f32[87] and z-depth f32[H, W] (None: no depth, NaN)."""
    asked = classes >= 0
    cmap = _asked_maps(probs, classes)
    if depth is None:
        depth = jnp.full(masks.shape[1:], jnp.nan)
    return View(**_walk_layers(probs), class_map=cmap,
                masks=masks & asked[:, None, None], manipulable=manip,
                depth=depth.astype(jnp.float16))


def _true_masks(semantic, classes):
    return semantic[None] == classes[:, None, None]


@dataclasses.dataclass(frozen=True)
class Perception:
    """A source, its static settings and its parameters; `init`/`reset` make its state."""

    name: str
    sim: SimConfig
    grid: int = 100
    cell: float = 0.25
    params: Any = dataclasses.field(default=None, compare=False, repr=False)
    masks: str = "grounding"      # escape's mask rule (MASK_RULES)
    mask_cells: bool = False      # escape: the masks lifted by predicted depth join class_map
    target_evidence: bool = False  # escape, gt-masks: the memory's lifted evidence joins class_map
    nav_max: bool = False         # escape, gt-masks: navigable / obstacle / top without the share

    @property
    def is_oracle(self) -> bool:
        return self.name == "oracle"

    @property
    def gt_masks(self) -> bool:
        return self.name in ("oracle", "gt-masks")

    @property
    def lifts(self) -> bool:
        """Its state is a lifted map (the oracle's bool[G, G, 87], film's `FilmMap`) rather
        than ESCAPE's Memory."""
        return self.name in ("oracle", "film")

    def init(self, batch: int):
        """The perception state of `batch` fresh episodes."""
        one = self._fresh()
        return jax.tree.map(lambda a: jnp.broadcast_to(a, (batch,) + a.shape), one)

    def reset(self, state, lane: int):
        """`state` with episode `lane` started afresh."""
        return _set_lane(state, lane, self._fresh())

    def _fresh(self):
        if self.name == "film":
            return film_fresh(self.grid)
        if self.lifts:
            return jnp.zeros((self.grid, self.grid, cat.NUM_CLASSES), bool)
        from escape_jax import mapping
        return mapping.init_memory(self.params["mapping"], self.params["mcfg"])

    def step(self, state, frames, poses, last_ok, classes, world):
        """(state, View on the host) after one more frame per episode."""
        if self.is_oracle and world is None:
            raise ValueError("the oracle perception reads the world state: pass world=")
        state, view = self._step_fn()(self.params_tree(), state, frames,
                                      jnp.asarray(poses, jnp.float32), jnp.asarray(last_ok, bool),
                                      jnp.asarray(classes, jnp.int32), world)
        return state, jax.device_get(view)

    def _step_fn(self):
        if self.is_oracle:
            return _oracle_step(self.sim, self.cell)
        p = self.params
        if self.name == "film":
            return _film_step(self.sim, p["mcfg"], p["moncfg"], self.cell)
        return _escape_step(self.sim, p["mcfg"], p["moncfg"], self.cell, self.gt_masks,
                            self.masks, self.mask_cells, self.target_evidence, self.nav_max)

    def params_tree(self):
        if self.is_oracle:
            return {}
        return {"mapping": self.params["mapping"], "monitor": self.params["monitor"]}


@jax.jit
def _set_lane(state, lane, one):
    return jax.tree.map(lambda a, b: a.at[lane].set(b), state, one)


def lift_frame(m, semantic, instance, depth, pose, sim: SimConfig, cell: float):
    """`m` with a frame's pixels of instance >= 0 lifted at the agent's dead-reckoned pose
    (start frame: origin 0), exactly as the map label is built."""
    from escape_jax.sim.labels import update_map_at
    return update_map_at(m, semantic, instance, depth, pose[:2], pose[2], pose[3], jnp.zeros(2),
                         sim, cell)


@functools.lru_cache(maxsize=None)
def _oracle_step(sim: SimConfig, cell: float):
    from escape_jax.sim.labels import monitor_label

    def one(m, frame, pose, classes, world):
        m = lift_frame(m, frame.semantic, frame.instance, frame.depth, pose, sim, cell)
        manip = monitor_label(world, frame.instance, sim).astype(jnp.float32)
        return m, _summary(m.astype(jnp.float32), classes,
                           _true_masks(frame.semantic, classes), manip, frame.depth)

    def step(params, state, frames, poses, last_ok, classes, world):
        del params, last_ok
        return jax.vmap(one)(state, frames, poses, classes, world)

    return jax.jit(step)


def _manipulable(moncfg, cell: float):
    """(monitor params, rgb, map probabilities f32[G, G, 87], pose) -> f32[87]: the shipped
    monitor on the frame and the map's egocentric crop, as it was trained."""
    from escape_jax.model.esm import normalise_frame
    from escape_jax.model.monitor import Monitor
    from escape_jax.train.monitor import agent_crop

    monitor = Monitor(width=moncfg.width)

    def manip(params, rgb, probs, pose):
        crop = agent_crop(probs, pose, moncfg.crop, cell)
        x = normalise_frame(rgb, moncfg.image_size)
        return jax.nn.sigmoid(monitor.apply(params, x[None], crop[None])[0])

    return manip


def _batched(one):
    """The jitted batch step of `one(params, state, frame, pose, classes)`: RGB and pose
    only (never the world)."""
    def step(params, state, frames, poses, last_ok, classes, world):
        del last_ok, world
        return jax.vmap(lambda m, f, p, c: one(params, m, f, p, c))(state, frames, poses, classes)

    return jax.jit(step)


def class_agreement(params, feat2d, classes, size: int):
    """bool[K, size, size]: where the 2D class vectors' likeliest class is each of `classes`
    i32[K] (the margin of its logit over the best other class, resized bilinearly, > 0)."""
    from escape_jax.mapping import upsample_masks
    from escape_jax.model.grounding import mask_logits

    logits = mask_logits(params["params"]["grounder"]["class_embed"], feat2d)   # 87, h, w
    top2 = jax.lax.top_k(jnp.moveaxis(logits, 0, -1), 2)[0]                     # h, w, 2
    own = logits[classes]                                                       # K, h, w
    other = jnp.where(own >= top2[None, ..., 0], top2[None, ..., 1], top2[None, ..., 0])
    return upsample_masks(own - other, size) > 0


def static_masks(params, feat2d, classes, size: int):
    """bool[K, size, size]: `classes`' masks from their static 2D class vectors scoring the
    frame's features (logit > 0; the paper's "w/ SQ", and the film source's masks)."""
    from escape_jax.mapping import upsample_masks
    from escape_jax.model.grounding import mask_logits

    logits = mask_logits(params["params"]["grounder"]["class_embed"][classes], feat2d)
    return upsample_masks(logits, size) > 0


def lifted_masks(masks, depth, pose, sim: SimConfig, grid: int, cell: float,
                 least_px: float, share: float = 0.25):
    """f32[K, G, G]: where each mask bool[K, S, S] lies on the map by a z-depth image f32[S, S]
    seen at `pose` (start frame): the cells holding at least `share` of the mask's densest
    cell's pixels, for a mask of at least `least_px` pixels (edge pixels take the depth of
    what lies behind, so the sparse cells are left out)."""
    from escape_jax.geometry import pixel_cells

    cells, on = pixel_cells(depth, pose[:2], pose[2], pose[3], sim.fov_deg, sim.camera_height,
                            grid, cell, jnp.zeros(2))

    def one(mask):
        counts = jnp.zeros(grid * grid).at[cells.reshape(-1)].add((mask & on).reshape(-1))
        keep = (counts >= share * counts.max()) & (counts > 0) & (mask.sum() >= least_px)
        return keep.reshape(grid, grid).astype(jnp.float32)

    return jax.vmap(one)(masks)


def unshared_logits(params, mcfg, mem, map_logits):
    """f32[G, G, 87]: the map logits with the lift's evidence read as its running maximum
    alone, as a checkpoint switched to `lift_share=False` reads the same memory. The share
    rule keeps a class off a cell where it is a small part of what was lifted there: right
    for targets (fewer false ones), wrong for obstacles, which it thins into unknown or
    Floor-only cells the agent then walks into (docs/agent.md, `--nav-max`). The readout is
    linear in the evidence: only its two reads differ."""
    from escape_jax.model.lift import LiftReadout

    readout = {"params": params["params"]["lift_readout"]}
    plain = dataclasses.replace(mcfg, lift_share=False)
    k = mcfg.num_classes
    delta = (LiftReadout(plain).apply(readout, mem.evidence[..., :k])
             - LiftReadout(mcfg).apply(readout, mem.evidence))
    return map_logits + delta.reshape(map_logits.shape)


@functools.lru_cache(maxsize=None)
def _escape_step(sim: SimConfig, mcfg, moncfg, cell: float, gt_masks: bool, rule: str,
                 mask_cells: bool, target_evidence: bool = False, nav_max: bool = False):
    from escape_jax import mapping
    from escape_jax.model.depth import expected_depth
    from escape_jax.model.lift import class_evidence

    size = sim.resolution
    manipulable = _manipulable(moncfg, cell)
    if rule != "grounding" and not mcfg.class_embed:
        raise UserError(f"masks={rule} reads the 2D class vectors: the perception checkpoint "
                        f"has class_embed=False")
    if target_evidence and not mcfg.lift:
        raise UserError("target_evidence reads the memory's lifted evidence: the perception "
                        "checkpoint has lift=False")
    if mask_cells and not mcfg.depth_bins:
        raise UserError("mask_cells lifts the masks by the depth head: the perception "
                        "checkpoint has depth_bins=0")
    if nav_max and not (mcfg.lift and mcfg.lift_share):
        raise UserError("nav_max reads the lift's running maximum beside lift_share's share: "
                        f"the perception checkpoint has lift={mcfg.lift}, "
                        f"lift_share={mcfg.lift_share}")
    if mask_cells:                       # as small a mask as the default policy acts on
        from escape_jax.agent.policy import PolicyConfig
        least_px = PolicyConfig().least_mask_px(size * size)

    def one(params, mem, frame, pose, classes):
        mem, out = mapping.mapping_step(params["mapping"], mem,
                                        mapping.Observation(rgb=frame.rgb, pose=pose))
        probs = jax.nn.sigmoid(out.map_logits)
        if gt_masks:
            masks = _true_masks(frame.semantic, classes)
        elif rule == "static":
            masks = static_masks(params["mapping"], out.feat2d, jnp.maximum(classes, 0), size)
        else:
            masks = mapping.grounding(params["mapping"], mem, out, jnp.maximum(classes, 0),
                                      size=size) > 0
            if rule == "agree":
                masks &= class_agreement(params["mapping"], out.feat2d,
                                         jnp.maximum(classes, 0), size)
        depth = None if out.depth_logits is None else expected_depth(out.depth_logits, mcfg, size)
        view = _summary(probs, classes, masks,
                        manipulable(params["monitor"], frame.rgb, probs, pose), depth)
        if nav_max:
            view = view.replace(**_walk_layers(jax.nn.sigmoid(
                unshared_logits(params["mapping"], mcfg, mem, out.map_logits))))
        if mask_cells:
            seen = lifted_masks(view.masks, depth, pose, sim, mcfg.grid_size, cell, least_px)
            view = view.replace(class_map=jnp.maximum(view.class_map, seen))
        if target_evidence:
            ev = _asked_maps(class_evidence(mem.evidence, mcfg), classes)
            view = view.replace(class_map=jnp.maximum(view.class_map, ev))
        return mem, view

    return _batched(one)


def film_frame(params, mcfg, rgb, size: int):
    """What FILM-style mapping reads off one RGB frame, at the frame's resolution `size`:
    (class logits f32[87, S, S] from every class's vector and the 2D features, as the image
    objective scores them; semantic i32[S, S] their argmax; lifted bool[S, S] where that
    class's logit > 0; depth f32[S, S] the expected depth under the depth head's bins)."""
    from escape_jax.mapping import upsample_masks
    from escape_jax.model.depth import expected_depth
    from escape_jax.model.esm import EpisodicSpatialMemory, normalise_frame
    from escape_jax.model.grounding import mask_logits

    feat, depth_logits = EpisodicSpatialMemory(mcfg).apply(
        params, normalise_frame(rgb, mcfg.image_size),
        method=EpisodicSpatialMemory.pixels_and_depth)
    logits = upsample_masks(mask_logits(params["params"]["grounder"]["class_embed"], feat), size)
    semantic = jnp.argmax(logits, 0)
    lifted = jnp.max(logits, 0) > 0
    return logits, semantic, lifted, expected_depth(depth_logits, mcfg, size)


@struct.dataclass
class FilmMap:
    """The film source's cumulative map: how many frames lifted each class into each cell
    (i16[G, G, 87]) and how many lifted anything into it (i16[G, G]); `film_map` reads it."""
    hits: Any
    looks: Any


def film_fresh(grid: int) -> FilmMap:
    return FilmMap(hits=jnp.zeros((grid, grid, cat.NUM_CLASSES), jnp.int16),
                   looks=jnp.zeros((grid, grid), jnp.int16))


def film_lift(m: FilmMap, semantic, lifted, depth, pose, sim: SimConfig, cell: float) -> FilmMap:
    """`m` after one frame: its pixels where `lifted` put their class `semantic` in the cells
    `depth` places them in from the dead-reckoned `pose`, as the map label is built."""
    from escape_jax.sim.labels import frame_cells
    seen = frame_cells(m.hits.shape[0], semantic, jnp.where(lifted, 0, -1), depth, pose[:2],
                       pose[2], pose[3], jnp.zeros(2), sim, cell)
    return FilmMap(hits=m.hits + seen, looks=m.looks + jnp.any(seen, -1))


def film_map(m: FilmMap, share: float = 0.0):
    """bool[G, G, 87]: the classes lifted into a cell by at least the share `share` of the
    frames that lifted anything there (0: by any frame), Floor only where alone (the label's
    rule); `MappingConfig.film_share`."""
    from escape_jax.sim.labels import floor_where_alone
    frac = m.hits / jnp.maximum(m.looks, 1)[..., None]
    return floor_where_alone((m.hits > 0) & (frac >= share))


@functools.lru_cache(maxsize=None)
def _film_step(sim: SimConfig, mcfg, moncfg, cell: float):
    manipulable = _manipulable(moncfg, cell)

    def one(params, m, frame, pose, classes):
        logits, semantic, lifted, depth = film_frame(params["mapping"], mcfg, frame.rgb,
                                                     sim.resolution)
        m = film_lift(m, semantic, lifted, depth, pose, sim, cell)
        probs = film_map(m, mcfg.film_share).astype(jnp.float32)
        return m, _summary(probs, classes, logits[jnp.maximum(classes, 0)] > 0,
                           manipulable(params["monitor"], frame.rgb, probs, pose), depth)

    return _batched(one)


FILM_TRAINING = "escape train film --data DATA --workdir RUN"   # exports to RUN/export


def check_film(perception_dir=None) -> None:
    """A UserError unless the perception checkpoint (default: the shipped film_cpu) can serve
    the film source; reads its meta only."""
    from escape_jax.eval.run_perception import perception_config, shipped_perception

    if perception_dir is None and not shipped_perception("film").exists():
        raise UserError(f"no film checkpoint is shipped: train one with `{FILM_TRAINING}` and "
                        f"pass --perception-dir RUN/export")
    path, mcfg, _ = perception_config(perception_dir, "film")
    if not (mcfg.depth_bins and mcfg.class_embed):
        raise UserError(
            f"--perception film needs a perception checkpoint with a depth head and class "
            f"vectors; {path} has depth_bins={mcfg.depth_bins}, class_embed={mcfg.class_embed}: "
            f"train one with `{FILM_TRAINING}` and pass --perception-dir RUN/export")


def load(name: str, sim: SimConfig, perception_dir=None, monitor_dir=None,
         masks: str = "grounding", mask_cells: bool = False,
         target_evidence: bool = False, nav_max: bool = False) -> Perception:
    """A source by name; escape, gt-masks and film load the shipped (or given) checkpoints
    (film's must have a depth head and class vectors: `check_film`). `masks` is escape's mask
    rule."""
    if name not in SOURCES:
        raise ValueError(f"unknown perception {name!r}; known: {', '.join(SOURCES)}")
    if masks not in MASK_RULES or (masks != "grounding" and name != "escape"):
        raise ValueError(f"masks={masks!r}: known rules {', '.join(MASK_RULES)}, and only "
                         f"escape's masks have a rule (got perception {name!r})")
    if name == "oracle":
        return Perception(name, sim)
    from escape_jax.eval.run_perception import load_monitor, load_perception

    if name == "film":
        check_film(perception_dir)
    mparams, mcfg, _ = load_perception(perception_dir, name)
    monparams, moncfg = load_monitor(monitor_dir)
    return Perception(name, sim, mcfg.grid_size, mcfg.cell,
                      {"mapping": mparams, "mcfg": mcfg, "monitor": monparams, "moncfg": moncfg},
                      masks, mask_cells, target_evidence, nav_max)


def numpy_view(view: View) -> View:
    return jax.tree.map(np.asarray, view)

"""Train ESCAPE's perception: the mapping step scanned over windows of expert frames.

L = L_map + lambda * L_img (paper section 3.2): binary cross-entropy of the 87-class map logits
against the cumulative map label at every step, and of the grounding masks (memory-pooled class
queries scored against 2D features) against the true class masks of the frame. Optional
soft-Dice terms (`dice_map`, `dice_img`; off in the paper preset) weigh each present class
equally however few cells or pixels it covers. `objective="image"` is a cheaper pretraining
stage (not in the paper): single frames, the masks of all 87 classes scored with the class
vectors alone, which trains the backbone and pixel head that OME and grounding read ~20x
faster per frame than the scanned joint objective.

One jitted `train_step(state, batch) -> (state, metrics)`: `vmap` over the batch's episodes,
`lax.scan` over each window's frames. Batches are a pure function of (seed, step), so a resumed
run sees exactly the data an uninterrupted one would; the batch axis is sharded over all devices
(`jax.sharding`, a 1-D mesh named "batch") and parameters are replicated.
"""

from __future__ import annotations

import dataclasses
import functools
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
import optax
from flax import struct

from escape_jax import categories as cat
from escape_jax import mapping
from escape_jax.config import SimConfig
from escape_jax.errors import UserError
from escape_jax.model.config import MappingConfig
from escape_jax.model.esm import EpisodicSpatialMemory, normalise_frame
from escape_jax.model.depth import depth_loss
from escape_jax.model.grounding import mask_logits
from escape_jax.records import TrajectoryDataset, batched_renderer, window_labeller
from escape_jax.train.augment import black_frames, origin_shifts, quarter_turns
from escape_jax.train.checkpoint import CheckpointError, load_params, read_meta
from escape_jax.train.config import PerceptionTrainConfig
from escape_jax.train.loop import fit
from escape_jax.train.optim import make_optimizer


@struct.dataclass
class TrainState:
    step: jax.Array
    params: Any
    opt_state: Any


def weighted_bce(logits, labels, pos_weight: float):
    """Mean BCE with the positive term scaled by `pos_weight`."""
    labels = labels.astype(logits.dtype)
    logp = jax.nn.log_sigmoid(logits)
    log1mp = jax.nn.log_sigmoid(-logits)
    return -jnp.mean(pos_weight * labels * logp + (1.0 - labels) * log1mp)


def soft_dice(logits, labels, axes):
    """Mean over the classes present in `labels` of 1 - soft Dice (sigmoid probabilities);
    the class axis is the one not in `axes`. 0 when no class is present."""
    p = jax.nn.sigmoid(logits)
    y = labels.astype(logits.dtype)
    inter, total = jnp.sum(p * y, axes), jnp.sum(p + y, axes)
    present = jnp.sum(y, axes) > 0
    dice = 1.0 - (2.0 * inter + 1.0) / (total + 1.0)
    return jnp.sum(jnp.where(present, dice, 0.0)) / jnp.maximum(jnp.sum(present), 1)


def episode_losses(params, mcfg: MappingConfig, tcfg: PerceptionTrainConfig, ep: dict, rng):
    """(L_map, L_img, L_depth) averaged over the frames of one window (L_depth 0 without a
    depth head)."""
    mem = mapping.init_memory(params, mcfg, (0.0, 0.0))

    def body(mem, xs):
        rgb, pose, map_label, semantic, classes, depth, t = xs
        key = None if rng is None else jax.random.fold_in(rng, t)
        mem, out = mapping.mapping_step(params, mem, mapping.Observation(rgb=rgb, pose=pose), key)
        l_map = weighted_bce(out.map_logits, map_label, tcfg.pos_weight)
        if tcfg.dice_map:
            l_map = l_map + tcfg.dice_map * soft_dice(out.map_logits, map_label, (0, 1))
        masks = mapping.grounding(params, mem, out, classes, size=semantic.shape[0])
        l_img = mask_loss(masks, semantic[None] == classes[:, None, None], tcfg)
        l_depth = depth_loss(out.depth_logits, depth, mcfg) if mcfg.depth_bins else 0.0
        return mem, (l_map, l_img, l_depth)

    t = jnp.arange(ep["rgb"].shape[0])
    depth = ep["depth"] if mcfg.depth_bins else t
    _, (l_map, l_img, l_depth) = jax.lax.scan(
        body, mem, (ep["rgb"], ep["pose"], ep["map_label"], ep["semantic"], ep["classes"],
                    depth, t))
    return l_map.mean(), l_img.mean(), jnp.mean(l_depth)


def mask_loss(masks, target, tcfg: PerceptionTrainConfig):
    """L_img of one frame: BCE of mask logits f32[K, H, W] against bool targets (+ soft Dice
    over the classes present)."""
    loss = weighted_bce(masks, target, tcfg.img_pos_weight)
    if tcfg.dice_img:
        loss = loss + tcfg.dice_img * soft_dice(masks, target, (1, 2))
    return loss


def frame_loss(params, mcfg: MappingConfig, tcfg: PerceptionTrainConfig, rgb, semantic):
    """The image objective of one frame: every class's mask from its class vector and the 2D
    features (no memory), scored like L_img against the true masks."""
    return frame_losses(params, mcfg, tcfg, rgb, semantic)[0]


def frame_losses(params, mcfg: MappingConfig, tcfg: PerceptionTrainConfig, rgb, semantic,
                 depth=None):
    """(`frame_loss`, the depth head's loss on the true depth f32[S, S]; 0 without a depth
    head or a depth)."""
    if not mcfg.class_embed:
        raise UserError("objective='image' trains the class vectors: needs a mapping config "
                         "with class_embed=True")
    feat, depth_logits = EpisodicSpatialMemory(mcfg).apply(
        params, normalise_frame(rgb, mcfg.image_size), method=EpisodicSpatialMemory.pixels_and_depth)
    table = params["params"]["grounder"]["class_embed"]
    masks = mapping.upsample_masks(mask_logits(table, feat), semantic.shape[0])
    classes = jnp.arange(mcfg.num_classes)
    l_img = mask_loss(masks, semantic[None] == classes[:, None, None], tcfg)
    use_depth = mcfg.depth_bins and depth is not None
    return l_img, depth_loss(depth_logits, depth, mcfg) if use_depth else jnp.float32(0.0)


def image_trainable(params):
    """bool pytree: what the image objective trains (backbone, pixel and depth heads, class
    vectors)."""
    def keep(path, _):
        keys = [getattr(k, "key", None) for k in path]
        return (keys[1] in ("backbone", "pixel_head", "depth_head")
                or keys[1:3] == ["grounder", "class_embed"])
    return jax.tree_util.tree_map_with_path(keep, params)


def readout_params(params):
    """bool pytree: the lift readout's per-class gains and biases (`readout_lr_scale` applies
    to them; its class-mixing matrix, 87 x 87 and summed over classes, keeps the base rate)."""
    def pick(path, _):
        keys = [getattr(k, "key", None) for k in path]
        return keys[1] == "lift_readout" and keys[2] in ("gain", "bias")
    return jax.tree_util.tree_map_with_path(pick, params)


def make_train_step(mcfg: MappingConfig, tcfg: PerceptionTrainConfig, tx):
    mcfg = dataclasses.replace(mcfg, dense_sampling=tcfg.dense_sampling)

    def loss_fn(params, batch, rng):
        if tcfg.objective == "image":
            depth = batch["depth"] if mcfg.depth_bins else batch["semantic"]
            l_img, l_depth = jax.vmap(lambda r, s, d: frame_losses(params, mcfg, tcfg, r, s, d))(
                batch["rgb"], batch["semantic"], depth)
            l_img, l_depth = l_img.mean(), l_depth.mean()
            parts = {"l_img": l_img, **({"l_depth": l_depth} if mcfg.depth_bins else {})}
            return l_img + tcfg.lambda_depth * l_depth, parts
        keys = jax.random.split(rng, batch["rgb"].shape[0])
        l_map, l_img, l_depth = jax.vmap(
            lambda ep, k: episode_losses(params, mcfg, tcfg, ep, k))(batch, keys)
        l_map, l_img, l_depth = l_map.mean(), l_img.mean(), l_depth.mean()
        parts = {"l_map": l_map, "l_img": l_img, **({"l_depth": l_depth} if mcfg.depth_bins else {})}
        return l_map + tcfg.lambda_img * l_img + tcfg.lambda_depth * l_depth, parts

    def train_step(state: TrainState, batch: dict):
        rng = jax.random.fold_in(jax.random.key(tcfg.seed), state.step)
        (loss, parts), grads = jax.value_and_grad(loss_fn, has_aux=True)(state.params, batch, rng)
        updates, opt_state = tx.update(grads, state.opt_state, state.params)
        params = optax.apply_updates(state.params, updates)
        metrics = {"loss": loss, **parts, "grad_norm": optax.tree.norm(grads)}
        return TrainState(step=state.step + 1, params=params, opt_state=opt_state), metrics

    return train_step


def pick_classes(semantic: np.ndarray, k: int, rng: np.random.Generator) -> np.ndarray:
    """i32[k] grounding targets of a frame: the classes present (largest first), then others."""
    ids, counts = np.unique(semantic, return_counts=True)
    present = [int(i) for i in ids[np.argsort(-counts)] if i != cat.OTHER_CLASS][:k]
    rest = np.setdiff1d(np.arange(cat.NUM_CLASSES), present)
    fill = rng.choice(rest, size=k - len(present), replace=False) if k > len(present) else []
    return np.asarray(present + list(fill), np.int32)


def batch_at(ds: TrajectoryDataset, step: int, tcfg: PerceptionTrainConfig, sim: SimConfig,
             mcfg: MappingConfig, render, labeller) -> dict:
    """The training batch of `step`: a pure function of (seed, step)."""
    rng = np.random.default_rng([tcfg.seed, step])
    if tcfg.objective == "image":                  # `batch` single frames of any trajectory
        items = []
        for i in rng.integers(0, len(ds), size=tcfg.batch):
            rec = ds[int(i)]
            items.append((rec, int(rng.integers(0, rec.length + 1))))
        w = ds.window_arrays(items, 1, mcfg.grid_size, render, maps=False)
        w = black_frames(w) if tcfg.control == "black" else w
        out = {"rgb": w["rgb"][:, 0], "semantic": w["semantic"][:, 0]}
        return {**out, "depth": w["depth"][:, 0]} if mcfg.depth_bins else out
    usable = ds.usable(tcfg.window)
    picks = rng.choice(len(usable), size=tcfg.batch, replace=len(usable) < tcfg.batch)
    items = []
    for p in picks:
        rec = ds[int(usable[p])]
        t0 = int(rng.integers(0, rec.length + 2 - tcfg.window))
        items.append((rec, t0))
    shifts = (origin_shifts(rng, tcfg.batch, tcfg.shift_cells, mcfg.cell)
              if tcfg.shift_cells else None)
    w = ds.window_arrays(items, tcfg.window, mcfg.grid_size, render, labeller, shifts=shifts)
    if tcfg.rotate:
        w = quarter_turns(w, rng.integers(0, 4, size=tcfg.batch), mcfg.grid_size, mcfg.cell)
    if tcfg.control == "black":
        w = black_frames(w)
    classes = np.stack([[pick_classes(s, tcfg.classes_per_frame, rng) for s in ep]
                        for ep in w["semantic"]])
    out = {"rgb": w["rgb"], "pose": w["pose"], "map_label": w["map_label"],
           "semantic": w["semantic"], "classes": classes}
    return {**out, "depth": w["depth"]} if mcfg.depth_bins else out


@functools.lru_cache(maxsize=8)
def compiled_step(mcfg: MappingConfig, tcfg: PerceptionTrainConfig):
    """(jitted train_step, optimiser) for a configuration, compiled once per process."""
    tx = make_optimizer(tcfg.lr, tcfg.steps, tcfg.warmup, tcfg.weight_decay, tcfg.clip,
                        image_trainable if tcfg.objective == "image" else None,
                        readout_params, tcfg.readout_lr_scale)
    return jax.jit(make_train_step(mcfg, tcfg, tx), donate_argnums=(0,)), tx


def init_state(mcfg: MappingConfig, tcfg: PerceptionTrainConfig, tx) -> TrainState:
    """Fresh parameters from the seed, or those of the exported folder `tcfg.init` (its
    parameters replace the fresh ones; parameters it lacks, such as a `class_embed` table
    added for fine-tuning, keep their initial values)."""
    params = mapping.init_params(tcfg.seed, mcfg)
    if tcfg.init:
        params = _start_from(tcfg.init, mcfg, params)
    return TrainState(step=jnp.int32(0), params=params, opt_state=tx.init(params))


# switches a run may change when it starts from an export: the same params otherwise, or new
# ones kept at their initialisation (a start that would drop the export's params is refused)
FREE_KEYS = ("dense_sampling", "pooling", "class_embed", "dropout", "ome_ring",
             "ome_anchor_prior", "ome_geometry", "depth_bins", "depth_max",
             "depth_weighting", "depth_evidence", "lift", "fine_masks", "lift_width",
             "lift_mean", "lift_slots", "lift_heights", "lift_columns", "lift_winner",
             "lift_winner_margin", "lift_share", "film_share")
# Table 2's removals (`use_ome=False`, `use_mru=False`): a variant starts from the same export
# as ESCAPE (the same recipe and budget) and leaves out the removed block's parameters
REMOVED = {"use_ome": ("['ome']", "['norm2']"), "use_mru": ("['mru']", "['norm1']")}


def _start_from(folder: str, mcfg: MappingConfig, fresh):
    theirs = read_meta(folder).get("mapping", {})
    ours = dataclasses.asdict(mcfg)
    free = FREE_KEYS + tuple(REMOVED)
    diff = sorted(k for k in ours if k not in free and theirs.get(k, ours[k]) != ours[k])
    if diff:
        raise CheckpointError(f"{folder}: trained with another mapping config "
                              f"(differs in {', '.join(diff)}); cannot start from it")
    # a key the folder's meta lacks was at its default then (older runs)
    like_cfg = dataclasses.replace(mcfg, **{f.name: theirs.get(f.name, f.default)
                                            for f in dataclasses.fields(MappingConfig)
                                            if f.name in free})
    loaded, _ = load_params(folder, mapping.init_params(0, like_cfg))
    have = {jax.tree_util.keystr(k): v for k, v in jax.tree_util.tree_flatten_with_path(loaded)[0]}
    want = {jax.tree_util.keystr(k) for k, _ in jax.tree_util.tree_flatten_with_path(fresh)[0]}
    removed = tuple(part for key, parts in REMOVED.items()
                    if getattr(like_cfg, key) and not getattr(mcfg, key) for part in parts)
    dropped = sorted(k for k in have if k not in want and not any(r in k for r in removed))
    if dropped:
        more = " ..." if len(dropped) > 4 else ""
        raise CheckpointError(f"{folder}: its switches (its meta.json's mapping) have "
                              f"parameters this config lacks, which would be dropped: "
                              f"{', '.join(dropped[:4])}{more}; set the same switches "
                              f"(--map-set)")
    return jax.tree_util.tree_map_with_path(
        lambda k, v: have.get(jax.tree_util.keystr(k), v), fresh)


def run_meta(tcfg, mcfg, data: str) -> dict:
    return {"kind": "perception", "train": dataclasses.asdict(tcfg),
            "mapping": dataclasses.asdict(mcfg), "data": str(data)}


def train(tcfg: PerceptionTrainConfig, data: str | Path, workdir: str | Path,
          resume: bool = False, stop_after: int | None = None, mcfg: MappingConfig | None = None,
          quiet: bool = False, num_devices: int | None = None) -> TrainState:
    """Train (or resume) in `workdir` on the trajectory dataset `data`.

    `stop_after` ends the run early (tests of resuming); the batch is sharded over
    `num_devices` devices (default: all of them).
    """
    mcfg = mcfg or MappingConfig.preset(tcfg.mapping)
    ds = TrajectoryDataset(data)
    sim = SimConfig.default(resolution=mcfg.image_size)
    render = batched_renderer(sim)
    labeller = window_labeller(sim, mcfg.grid_size, mcfg.cell)
    step_fn, tx = compiled_step(mcfg, tcfg.step_config())
    image = tcfg.objective == "image"
    return fit(name="perception", state=init_state(mcfg, tcfg, tx), step_fn=step_fn,
               batch_fn=lambda step: batch_at(ds, step, tcfg, sim, mcfg, render, labeller),
               steps=tcfg.steps, batch=tcfg.batch,
               frames_per_batch=tcfg.batch * (1 if image else tcfg.window),
               checkpoint_every=tcfg.checkpoint_every, log_every=tcfg.log_every,
               workdir=workdir, meta=run_meta(tcfg, mcfg, data), resume=resume,
               stop_after=stop_after, quiet=quiet, num_devices=num_devices,
               curves=(("loss",) if image else ("loss", "l_map", "l_img"))
               + (("l_depth",) if mcfg.depth_bins else ()),
               meta_defaults=run_meta(PerceptionTrainConfig(), MappingConfig(), data))

"""Perception metrics: map mIoU, image (grounding) mIoU, and the monitor's precision and recall.

* Map mIoU: the predicted 87-class map (sigmoid > 0.5) against the cumulative map label, over
  every cell of every evaluated frame; IoU per class from the summed intersections and unions,
  averaged over the classes that occur (union > 0): a class predicted where it is never
  labelled counts as an IoU of 0 (`map_false_classes` says how many of the `map_classes`
  scored are such).
  Per group of classes (small pickupable objects, large furniture and receptacles, fixtures,
  Floor, Other = walls and the rest): the mIoU over the group's classes and its recall, the
  share of its labelled cells predicted (`group_scores`): the agent looks for small objects.
* Image mIoU: for each frame and each class present in its true semantic image, the grounding
  mask (sigmoid > 0.5, at the frame's resolution) against the class's true mask; summed per
  class, averaged over classes. These are the paper's Table 3 measures.
* Depth (a checkpoint with a depth head): the expected depth of the predicted bins at the
  frame's resolution against the simulator's, AbsRel = mean |d' - d| / d and delta < 1.25 =
  the share of pixels with max(d'/d, d/d') < 1.25, over every pixel of every evaluated frame
  (true depths beyond the head's `depth_max` count as they are).
* Monitor: per (frame, class) decisions against the monitor labels; precision, recall and F1.

`source="film"` scores the FILM-style depth-projection mapper on the same checkpoint: its map
is each frame's predicted semantics lifted at the predicted depth, cumulative (under the
checkpoint's `film_share` rule, `agent.perception.film_map`), its masks the class logits'
(`agent.perception.film_frame`).

Each trajectory is scanned from its first frame (the memory starts empty, as in an episode) for
at most `frames` frames; its map label is rendered at the model's input size, as in training.
The controls (`control="black"` / `"shift"`) score the same model without seeing / with its
grid moved, so that a map mIoU stands next to what the model gets without reading the frames.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

from escape_jax import categories as cat
from escape_jax import mapping
from escape_jax.config import SimConfig
from escape_jax.model.config import MappingConfig
from escape_jax.progress import Progress
from escape_jax.records import TrajectoryDataset, batched_renderer, window_labeller
from escape_jax.train.augment import black_frames, origin_shifts


def _miou(inter: np.ndarray, union: np.ndarray) -> float:
    ok = union > 0
    return float(np.mean(inter[ok] / union[ok])) if ok.any() else 0.0


SOURCES = ("escape", "film")


@functools.lru_cache(maxsize=8)
def make_episode_eval(mcfg: MappingConfig, source: str = "escape"):
    """Jitted (params, rgb[T], pose[T], map_label[T], semantic[T], depth[T], valid[T]) ->
    per-class sums and depth sums, compiled once per process, config and source.

    "escape" scans `mapping_step` over the memory (masks from memory-driven grounding);
    "film" lifts each frame's predicted semantics and depth into a cumulative map exactly as
    the label is built (`agent.perception.film_frame`; masks from the class logits)."""
    from escape_jax.agent.perception import film_frame, film_fresh, film_lift, film_map
    from escape_jax.model.depth import depth_scores, expected_depth

    if source not in SOURCES:
        raise ValueError(f"source must be one of {SOURCES}, got {source!r}")
    k = cat.NUM_CLASSES
    sim = SimConfig.default(resolution=mcfg.image_size)

    def predict(params, state, frame, pose, size, ok):
        """(state, map bool[G, G, 87], masks bool[87, S, S], depth f32[S, S] or None)."""
        if source == "film":
            logits, semantic, lifted, depth = film_frame(params, mcfg, frame, size)
            state = film_lift(state, semantic, lifted & (ok > 0), depth, pose, sim, mcfg.cell)
            return state, film_map(state, mcfg.film_share), logits > 0, depth
        state, out = mapping.mapping_step(params, state, mapping.Observation(rgb=frame, pose=pose))
        masks = mapping.grounding(params, state, out, jnp.arange(k), size=size) > 0
        depth = (None if out.depth_logits is None
                 else expected_depth(out.depth_logits, mcfg, size))
        return state, out.map_logits > 0, masks, depth

    def run(params, rgb, pose, map_label, semantic, depth, valid):
        if source == "film":
            state = film_fresh(mcfg.grid_size)
        else:
            state = mapping.init_memory(params, mcfg, (0.0, 0.0))

        def body(state, xs):
            frame, p, ml, sem, d, ok = xs
            state, pred, masks, dpred = predict(params, state, frame, p, sem.shape[0], ok)
            mi = jnp.sum(pred & ml, (0, 1)) * ok
            mu = jnp.sum(pred | ml, (0, 1)) * ok
            truth = sem[None] == jnp.arange(k)[:, None, None]
            present = jnp.any(truth, (1, 2)) & ok
            ii = jnp.sum(masks & truth, (1, 2)) * present
            iu = jnp.sum(masks | truth, (1, 2)) * present
            ds = jnp.zeros(3) if dpred is None else depth_scores(dpred, d, ok)
            return state, (mi, mu, ii, iu, ds, jnp.sum(ml, (0, 1)) * ok)

        _, sums = jax.lax.scan(body, state, (rgb, pose, map_label, semantic, depth, valid))
        return jax.tree.map(lambda x: x.sum(0), sums)

    return jax.jit(run)


CONTROLS = ("none", "black", "shift")


def default_shift(mcfg: MappingConfig) -> int:
    """Whole cells the `shift` control moves the origin by at most: a quarter of the grid."""
    return max(1, mcfg.grid_size // 4)


def evaluate_perception(params, mcfg: MappingConfig, data: str, frames: int = 32,
                        limit: int | None = None, quiet: bool = False, control: str = "none",
                        shift_cells: int | None = None, seed: int = 0,
                        source: str = "escape") -> dict:
    """Map and image mIoU (and Floor IoU) of `params` over the trajectories of a dataset, read
    by `source` (`make_episode_eval`); with a depth head, also the predicted depth's AbsRel and
    delta < 1.25 against the simulator's (None without one).

    `control` scores the same model without what it should read: "black" feeds black frames
    (same poses), "shift" moves each trajectory's grid origin by random whole cells (up to
    `shift_cells` per axis, default `default_shift`; drawn from `seed` and the trajectory's
    index) with the label re-lifted into the moved grid, so a map read from the frames keeps
    its score and a layout remembered per cell loses it; "black+shift" does both.
    """
    parts = set(control.split("+"))
    if not parts <= set(CONTROLS):
        raise ValueError(f"control must be one of {CONTROLS} (or several joined by '+'), got "
                         f"{control!r}")
    ds = TrajectoryDataset(data)
    sim = SimConfig.default(resolution=mcfg.image_size)
    render = batched_renderer(sim)
    labeller = window_labeller(sim, mcfg.grid_size, mcfg.cell)
    run = make_episode_eval(mcfg, source)
    k = cat.NUM_CLASSES
    acc = [np.zeros(k) for _ in range(4)] + [np.zeros(3), np.zeros(k)]
    n = len(ds) if limit is None else min(limit, len(ds))
    reach = default_shift(mcfg) if shift_cells is None else shift_cells
    with Progress(n, "eval perception", quiet=quiet) as bar:
        for i in range(n):
            rec = ds[i]
            t = min(frames, rec.length + 1)
            shifts = (origin_shifts(np.random.default_rng([seed, i]), 1, reach, mcfg.cell)
                      if "shift" in parts else None)
            w = ds.window_arrays([(rec, 0)], frames, mcfg.grid_size, render, labeller,
                                 shifts=shifts)
            w = black_frames(w) if "black" in parts else w
            arr = {key: w[key][0] for key in ("rgb", "pose", "map_label", "semantic", "depth")}
            valid = np.arange(frames) < t
            sums = run(params, arr["rgb"], arr["pose"], arr["map_label"], arr["semantic"],
                       arr["depth"], valid)
            for a, s in zip(acc, sums):
                a += np.asarray(s, np.float64)
            bar.update(1)
    floor = cat.FLOOR_CLASS
    rel, close, pixels = acc[4]
    has_depth = bool(mcfg.depth_bins) and pixels > 0
    return {"map_miou": _miou(acc[0], acc[1]), "image_miou": _miou(acc[2], acc[3]),
            "floor_iou": float(acc[0][floor] / acc[1][floor]) if acc[1][floor] else 0.0,
            "depth_absrel": float(rel / pixels) if has_depth else None,
            "depth_delta1": float(close / pixels) if has_depth else None,
            **group_scores(acc[0], acc[1], acc[5]),
            "map_classes": int(np.sum(acc[1] > 0)),
            "map_false_classes": int(np.sum((acc[1] > 0) & (acc[5] == 0))),
            "n": n, "frames": frames, "control": control, "source": source}


def group_scores(inter: np.ndarray, union: np.ndarray, label: np.ndarray) -> dict:
    """Per group of classes (`categories.MAP_GROUPS`): the map mIoU over its classes that occur
    (`map_miou_<group>`) and the share of its labelled cells predicted (`map_recall_<group>`,
    summed over the group's classes; 0 where nothing is labelled)."""
    out = {}
    for name, ids in cat.MAP_GROUPS.items():
        ids = list(ids)
        out[f"map_miou_{name}"] = _miou(inter[ids], union[ids])
        n = label[ids].sum()
        out[f"map_recall_{name}"] = float(inter[ids].sum() / n) if n else 0.0
    return out


def monitor_scores(pred: np.ndarray, label: np.ndarray) -> dict:
    """Precision, recall and F1 of boolean decisions against labels (any shape)."""
    tp = float(np.sum(pred & label))
    fp = float(np.sum(pred & ~label))
    fn = float(np.sum(~pred & label))
    p = tp / (tp + fp) if tp + fp else 0.0
    r = tp / (tp + fn) if tp + fn else 0.0
    f1 = 2 * p * r / (p + r) if p + r else 0.0
    return {"precision": p, "recall": r, "f1": f1, "positives": tp + fn}

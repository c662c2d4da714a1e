"""Perception metrics: map mIoU, image (grounding) mIoU, and the monitor's precision and recall.

* Map mIoU: the predicted 87-class map (sigmoid > 0.5) against the cumulative map label, over
  every cell of every evaluated frame; IoU per class from the summed intersections and unions,
  averaged over the classes that occur (union > 0).
* Image mIoU: for each frame and each class present in its true semantic image, the grounding
  mask (sigmoid > 0.5, at the frame's resolution) against the class's true mask; summed per
  class, averaged over classes. These are the paper's Table 3 measures.
* Monitor: per (frame, class) decisions against the monitor labels; precision, recall and F1.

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


@functools.lru_cache(maxsize=8)
def make_episode_eval(mcfg: MappingConfig):
    """Jitted (params, rgb[T], pose[T], map_label[T], semantic[T], valid[T]) -> per-class sums,
    compiled once per process and config."""
    k = cat.NUM_CLASSES

    def run(params, rgb, pose, map_label, semantic, valid):
        mem = mapping.init_memory(params, mcfg, (0.0, 0.0))

        def body(mem, xs):
            frame, p, ml, sem, ok = xs
            mem, out = mapping.mapping_step(params, mem, mapping.Observation(rgb=frame, pose=p))
            pred = out.map_logits > 0
            mi = jnp.sum(pred & ml, (0, 1)) * ok
            mu = jnp.sum(pred | ml, (0, 1)) * ok
            masks = mapping.grounding(params, mem, out, jnp.arange(k), size=sem.shape[0]) > 0
            truth = sem[None] == jnp.arange(k)[:, None, None]
            present = jnp.any(truth, (1, 2)) & ok
            ii = jnp.sum(masks & truth, (1, 2)) * present
            iu = jnp.sum(masks | truth, (1, 2)) * present
            return mem, (mi, mu, ii, iu)

        _, sums = jax.lax.scan(body, mem, (rgb, pose, map_label, semantic, valid))
        return jax.tree.map(lambda x: x.sum(0), sums)

    return jax.jit(run)


CONTROLS = ("none", "black", "shift")


def default_shift(mcfg: MappingConfig) -> int:
    """Whole cells the `shift` control moves the origin by at most: a quarter of the grid."""
    return max(1, mcfg.grid_size // 4)


def evaluate_perception(params, mcfg: MappingConfig, data: str, frames: int = 32,
                        limit: int | None = None, quiet: bool = False, control: str = "none",
                        shift_cells: int | None = None, seed: int = 0) -> dict:
    """Map and image mIoU (and Floor IoU) of `params` over the trajectories of a dataset.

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
    run = make_episode_eval(mcfg)
    k = cat.NUM_CLASSES
    acc = [np.zeros(k) for _ in range(4)]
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
            arr = {key: w[key][0] for key in ("rgb", "pose", "map_label", "semantic")}
            valid = np.arange(frames) < t
            sums = run(params, arr["rgb"], arr["pose"], arr["map_label"], arr["semantic"], valid)
            for a, s in zip(acc, sums):
                a += np.asarray(s, np.float64)
            bar.update(1)
    floor = cat.FLOOR_CLASS
    return {"map_miou": _miou(acc[0], acc[1]), "image_miou": _miou(acc[2], acc[3]),
            "floor_iou": float(acc[0][floor] / acc[1][floor]) if acc[1][floor] else 0.0,
            "n": n, "frames": frames, "control": control}


def monitor_scores(pred: np.ndarray, label: np.ndarray) -> dict:
    """Precision, recall and F1 of boolean decisions against labels (any shape)."""
    tp = float(np.sum(pred & label))
    fp = float(np.sum(pred & ~label))
    fn = float(np.sum(~pred & label))
    p = tp / (tp + fp) if tp + fp else 0.0
    r = tp / (tp + fn) if tp + fn else 0.0
    f1 = 2 * p * r / (p + r) if p + r else 0.0
    return {"precision": p, "recall": r, "f1": f1, "positives": tp + fn}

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


def evaluate_perception(params, mcfg: MappingConfig, data: str, frames: int = 32,
                        limit: int | None = None, quiet: bool = False) -> dict:
    """Map and image mIoU of `params` over the trajectories of a dataset folder."""
    ds = TrajectoryDataset(data)
    sim = SimConfig.default(resolution=mcfg.image_size)
    render = batched_renderer(sim)
    labeller = window_labeller(sim, mcfg.grid_size, mcfg.cell)
    run = make_episode_eval(mcfg)
    k = cat.NUM_CLASSES
    acc = [np.zeros(k) for _ in range(4)]
    n = len(ds) if limit is None else min(limit, len(ds))
    with Progress(n, "eval perception", quiet=quiet) as bar:
        for i in range(n):
            rec = ds[i]
            t = min(frames, rec.length + 1)
            w = ds.window_arrays([(rec, 0)], frames, mcfg.grid_size, render, labeller)
            arr = {key: w[key][0] for key in ("rgb", "pose", "map_label", "semantic")}
            valid = np.arange(frames) < t
            sums = run(params, arr["rgb"], arr["pose"], arr["map_label"], arr["semantic"], valid)
            for a, s in zip(acc, sums):
                a += np.asarray(s, np.float64)
            bar.update(1)
    return {"map_miou": _miou(acc[0], acc[1]), "image_miou": _miou(acc[2], acc[3]),
            "n": n, "frames": frames}


def monitor_scores(pred: np.ndarray, label: np.ndarray) -> dict:
    """Precision, recall and F1 of boolean decisions against labels (any shape)."""
    tp = float(np.sum(pred & label))
    fp = float(np.sum(pred & ~label))
    fn = float(np.sum(~pred & label))
    p = tp / (tp + fp) if tp + fp else 0.0
    r = tp / (tp + fn) if tp + fn else 0.0
    f1 = 2 * p * r / (p + r) if p + r else 0.0
    return {"precision": p, "recall": r, "f1": f1, "positives": tp + fn}

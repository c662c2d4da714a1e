"""Why the learned map is weak: diagnostics of a perception checkpoint on a collected dataset.

* `pillar_oracle_map_miou`: every class the TRUE semantic image shows at any of a cell's
  projected pillar anchors is marked in that cell, accumulated over the frames, and scored
  against the map label like `escape eval perception` scores the model. It checks that the
  label and the model's pillar geometry agree (a misaligned grid scores ~0) and bounds what
  sampling at the anchors alone places; it over-marks every cell along a ray.
* `map_logit_auc`: for each trajectory and each class in its final map label, the probability
  that the model's final map logit of a labelled cell exceeds that of an observed cell (some
  anchor in view at some frame) without the class; averaged over (trajectory, class). 0.5 is
  no ranking at all.
* `frame_dependence`: how far the memory of the visible cells moves when the frames are
  replaced by black ones (same poses), relative to how much those cells' features differ from
  each other (mean distance to their mean); ~0 would mean the memory ignores the image.
* `class_vector_image_miou`: image mIoU of the masks the per-class vectors alone give with the
  2D features (the `objective=image` pretraining's own masks, no memory), scored like
  `escape eval perception` scores the model's grounding.
* Linear probes (`--probe-data`, default runs/data/train): a ridge regression from features of
  the labelled cells of `--probe-trajectories` trajectories of that set to their multi-hot
  map label, scored on the evaluated cells as a mean AUC over the classes with >= 5 cells in
  both. `memory_probe_auc`: the final memory features of every cell seen in the window;
  `memory_probe_auc_visible_now`: only the cells visible in the last frame (what OME just
  wrote); `anchor_feature_probe_auc`: instead of the memory, the 2D features sampled at each
  cell's 4 projected anchors in the last frame it was visible (what OME could read); each
  row also gives `map_head_auc`, the model's own map logits on the same cells. A memory probe
  well below the anchor probe says the memory loses what the frame shows; far below its
  visible-now figure, that it does not keep what it saw.

    python benchmarks/perception_diagnostics.py --data runs/data/dev_unseen --trajectories 6 --json
"""

from __future__ import annotations

import argparse
import json

import jax
import numpy as np

from escape_jax import categories as cat
from escape_jax import mapping
from escape_jax.config import SimConfig
from escape_jax.eval.run_perception import load_perception
from escape_jax.model.esm import EpisodicSpatialMemory, cell_projection, normalise_frame
from escape_jax.model.grounding import mask_logits
from escape_jax.records import TrajectoryDataset, batched_renderer, window_labeller


def anchor_classes(mcfg, semantic: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """bool[G, G, 87]: the classes the semantic image shows at each cell's visible anchors."""
    g, s = mcfg.grid_size, semantic.shape[0]
    uv, ok = (np.asarray(a) for a in cell_projection(mcfg, pose, np.zeros(2, np.float32)))
    px = np.clip((uv * s).astype(int), 0, s - 1)
    cls = semantic[px[..., 1], px[..., 0]]                          # [N, D]
    out = np.zeros((g * g, cat.NUM_CLASSES), bool)
    cell, anchor = np.nonzero(ok)
    out[cell, cls[cell, anchor]] = True
    return out.reshape(g, g, -1)


def class_vector_masks(params, mcfg):
    """Jitted frame -> bool[87, S, S]: the class-vector masks (sigmoid > 0.5) of one frame."""
    model = EpisodicSpatialMemory(mcfg)

    def run(rgb):
        feat = model.apply(params, normalise_frame(rgb, mcfg.image_size),
                           method=EpisodicSpatialMemory.pixels)
        table = params["params"]["grounder"]["class_embed"]
        return mapping.upsample_masks(mask_logits(table, feat), rgb.shape[0]) > 0
    return jax.jit(run)


def anchor_features(params, mcfg):
    """Jitted (rgb[T], pose[T]) -> (f32[T, N, D * mask_dim] 2D features at each cell's
    anchors, zero where an anchor is out of view; bool[T, N] any anchor in view)."""
    model = EpisodicSpatialMemory(mcfg)

    def one(rgb, pose):
        feat = model.apply(params, normalise_frame(rgb, mcfg.image_size),
                           method=EpisodicSpatialMemory.pixels)
        uv, ok = cell_projection(mcfg, pose, np.zeros(2, np.float32))
        h, w = feat.shape[:2]
        ix = jax.numpy.clip((uv[..., 0] * w).astype(int), 0, w - 1)
        iy = jax.numpy.clip((uv[..., 1] * h).astype(int), 0, h - 1)
        f = feat[iy, ix] * ok[..., None]
        return f.reshape(f.shape[0], -1), ok.any(-1)
    return jax.jit(jax.vmap(one))


def probe_rows(params, mcfg, ds, n, frames, render, labeller, scan, feats):
    """Per labelled cell seen in the window: memory features, anchor features, label, map
    logits and whether the cell is visible in the last frame (numpy arrays)."""
    out = {k: [] for k in ("memory", "anchor", "label", "logits", "now")}
    for i in range(min(n, len(ds))):
        rec = ds[i]
        t = min(frames, rec.length + 1)
        w = ds.window_arrays([(rec, 0)], t, mcfg.grid_size, render, labeller)
        mem, res = scan(params, mapping.init_memory(params, mcfg), w["rgb"][0], w["pose"][0])
        label = w["map_label"][0, -1].reshape(-1, cat.NUM_CLASSES)
        anchor, hit = (np.asarray(x) for x in feats(w["rgb"][0], w["pose"][0]))
        seen = hit.any(0)
        last = t - 1 - np.argmax(hit[::-1], 0)                  # last frame each cell was hit
        keep = np.nonzero(seen & label.any(-1))[0]
        out["memory"].append(np.asarray(mem.features).reshape(len(label), -1)[keep])
        out["anchor"].append(anchor[last[keep], keep])
        out["label"].append(label[keep])
        out["logits"].append(np.asarray(res.map_logits[-1]).reshape(len(label), -1)[keep])
        out["now"].append(hit[-1][keep])
    return {k: np.concatenate(v) for k, v in out.items()}


def auc(score: np.ndarray, y: np.ndarray) -> float:
    """Probability that a positive scores above a negative (ties count half)."""
    s = np.r_[score[y], score[~y]]
    ranks = np.empty(len(s))
    ranks[np.argsort(s, kind="stable")] = np.arange(1, len(s) + 1)
    _, tie, count = np.unique(s, return_inverse=True, return_counts=True)
    ranks = (np.bincount(tie, ranks) / count)[tie]          # tied scores share their mean rank
    npos, nneg = int(y.sum()), int((~y).sum())
    return float((ranks[:npos].sum() - npos * (npos + 1) / 2) / (npos * nneg))


def probe_auc(train: dict, test: dict, key: str, rows: np.ndarray, ridge: float = 30.0) -> dict:
    """Mean test AUC of a ridge probe fit on train[key] (standardised), and of the model's
    own map logits, over the classes with >= 5 positives in both sets (test rows `rows`)."""
    x, y = train[key], train["label"].astype(np.float64)
    mu, sd = x.mean(0), x.std(0) + 1e-6
    a = np.c_[(x - mu) / sd, np.ones(len(x))]
    wts = np.linalg.solve(a.T @ a + ridge * np.eye(a.shape[1]), a.T @ y)
    score = np.c_[(test[key][rows] - mu) / sd, np.ones(int(rows.sum()))] @ wts
    yt, lg = test["label"][rows], test["logits"][rows]
    classes = [c for c in range(cat.NUM_CLASSES) if 5 <= yt[:, c].sum() < len(yt)
               and train["label"][:, c].sum() >= 5]
    return {"value": float(np.mean([auc(score[:, c], yt[:, c]) for c in classes])),
            "map_head_auc": float(np.mean([auc(lg[:, c], yt[:, c]) for c in classes])),
            "classes": len(classes), "cells": int(rows.sum())}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", required=True, help="dataset folder (escape alfred collect)")
    ap.add_argument("--perception", default=None, help="params folder (default: shipped)")
    ap.add_argument("--trajectories", type=int, default=6)
    ap.add_argument("--frames", type=int, default=32)
    ap.add_argument("--probe-data", default="runs/data/train",
                    help="dataset folder the linear probes are fit on ('' skips them)")
    ap.add_argument("--probe-trajectories", type=int, default=12)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    params, mcfg, _ = load_perception(a.perception)
    ds = TrajectoryDataset(a.data)
    sim = SimConfig.default(resolution=mcfg.image_size)
    render, labeller = batched_renderer(sim), window_labeller(sim, mcfg.grid_size, mcfg.cell)
    scan = jax.jit(mapping.scan_episode)
    masks = class_vector_masks(params, mcfg) if mcfg.class_embed else None
    k = cat.NUM_CLASSES
    inter, union, img_inter, img_union = (np.zeros(k) for _ in range(4))
    aucs: dict[str, list[float]] = {}
    moved, spread = [], []
    for i in range(min(a.trajectories, len(ds))):
        rec = ds[i]
        t = min(a.frames, rec.length + 1)
        w = ds.window_arrays([(rec, 0)], t, mcfg.grid_size, render, labeller)
        label = w["map_label"][0, -1]
        oracle = np.zeros_like(label)
        for sem, pose in zip(w["semantic"][0], w["pose"][0]):
            oracle |= anchor_classes(mcfg, sem, pose)
        inter += (oracle & label).sum((0, 1))
        union += (oracle | label).sum((0, 1))
        start = mapping.init_memory(params, mcfg)
        mem, out = scan(params, start, w["rgb"][0], w["pose"][0])
        logits, seen = np.asarray(out.map_logits[-1]), np.asarray(out.visible).any(0)
        black, _ = scan(params, start, np.zeros_like(w["rgb"][0]), w["pose"][0])
        vis = np.asarray(out.visible[-1])
        real, dark = np.asarray(mem.features)[vis], np.asarray(black.features)[vis]
        moved.append(np.linalg.norm(real - dark, axis=-1).mean())
        spread.append(np.linalg.norm(real - real.mean(0), axis=-1).mean())
        if masks is not None:
            for rgb, sem in zip(w["rgb"][0], w["semantic"][0]):
                m, truth = np.asarray(masks(rgb)), sem[None] == np.arange(k)[:, None, None]
                present = truth.any((1, 2))
                img_inter += (m & truth).sum((1, 2)) * present
                img_union += (m | truth).sum((1, 2)) * present
        for c in np.nonzero(label.any((0, 1)))[0]:
            pos, neg = logits[..., c][label[..., c]], logits[..., c][seen & ~label[..., c]]
            if len(neg):
                aucs.setdefault(cat.CLASSES[c], []).append(float((pos[:, None] > neg).mean()))
    occ = union > 0
    iou = dict(zip(np.asarray(cat.CLASSES)[occ], inter[occ] / union[occ]))
    rows = [{"name": "pillar_oracle_map_miou", "value": float(np.mean(list(iou.values()))),
             "unit": "mIoU", "floor": float(iou.get(cat.CLASSES[cat.FLOOR_CLASS], 0.0)),
             "best": {k: round(float(v), 3) for k, v in sorted(iou.items(), key=lambda kv: -kv[1])[:5]}},
            {"name": "map_logit_auc", "value": float(np.mean([x for v in aucs.values() for x in v])),
             "unit": "AUC", "floor": float(np.mean(aucs.get(cat.CLASSES[cat.FLOOR_CLASS], [np.nan])))},
            {"name": "frame_dependence", "value": float(np.mean(moved) / np.mean(spread)),
             "unit": "ratio", "moved": float(np.mean(moved)), "spread": float(np.mean(spread))}]
    if masks is not None:
        ok = img_union > 0
        rows.append({"name": "class_vector_image_miou", "unit": "mIoU",
                     "value": float(np.mean(img_inter[ok] / img_union[ok]))})
    if a.probe_data:
        feats = anchor_features(params, mcfg)
        fit = probe_rows(params, mcfg, TrajectoryDataset(a.probe_data), a.probe_trajectories,
                         a.frames, render, labeller, scan, feats)
        test = probe_rows(params, mcfg, ds, a.trajectories, a.frames, render, labeller, scan,
                          feats)
        every = np.ones(len(test["label"]), bool)
        for name, key, sel in (("memory_probe_auc", "memory", every),
                               ("memory_probe_auc_visible_now", "memory", test["now"]),
                               ("anchor_feature_probe_auc", "anchor", every)):
            rows.append({"name": name, "unit": "AUC", "probe_data": a.probe_data,
                         "probe_trajectories": a.probe_trajectories,
                         **probe_auc(fit, test, key, sel)})
    for r in rows:
        r.update(perception=a.perception or "shipped", data=a.data,
                 trajectories=min(a.trajectories, len(ds)), frames=a.frames)
        print(json.dumps(r) if a.json else f"{r['name']}: {r['value']:.3f}")


if __name__ == "__main__":
    main()

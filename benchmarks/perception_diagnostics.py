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
from escape_jax.train.dataset import TrajectoryDataset, batched_renderer, window_labeller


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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", required=True, help="dataset folder (escape alfred collect)")
    ap.add_argument("--perception", default=None, help="params folder (default: shipped)")
    ap.add_argument("--trajectories", type=int, default=6)
    ap.add_argument("--frames", type=int, default=32)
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
    for r in rows:
        r.update(perception=a.perception or "shipped", data=a.data,
                 trajectories=min(a.trajectories, len(ds)), frames=a.frames)
        print(json.dumps(r) if a.json else f"{r['name']}: {r['value']:.3f}")


if __name__ == "__main__":
    main()

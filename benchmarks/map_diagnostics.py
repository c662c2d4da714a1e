"""Why the learned map is weak: two diagnostics on a collected dataset.

* `pillar_oracle_map_miou`: every class the TRUE semantic image shows at any of a cell's
  projected pillar anchors is marked in that cell, accumulated over the frames, and scored
  against the map label like `escape eval perception` scores the model. It checks that the
  label and the model's pillar geometry agree (a misaligned grid scores ~0) and bounds what
  sampling at the anchors alone places; it over-marks every cell along a ray.
* `map_logit_auc`: for each trajectory and each class in its final map label, the probability
  that the model's final map logit of a labelled cell exceeds that of an observed cell (some
  anchor in view at some frame) without the class; averaged over (trajectory, class). 0.5 is
  no ranking at all.

    python benchmarks/map_diagnostics.py --data runs/data/dev_unseen --trajectories 6 --json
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
from escape_jax.model.esm import cell_projection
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
    inter, union = np.zeros(cat.NUM_CLASSES), np.zeros(cat.NUM_CLASSES)
    aucs: dict[str, list[float]] = {}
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
        _, out = scan(params, mapping.init_memory(params, mcfg), w["rgb"][0], w["pose"][0])
        logits, seen = np.asarray(out.map_logits[-1]), np.asarray(out.visible).any(0)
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
             "unit": "AUC", "floor": float(np.mean(aucs.get(cat.CLASSES[cat.FLOOR_CLASS], [np.nan]))),
             "perception": a.perception or "shipped"}]
    for r in rows:
        r.update(data=a.data, trajectories=min(a.trajectories, len(ds)), frames=a.frames)
        print(json.dumps(r) if a.json else f"{r['name']}: {r['value']:.3f} (Floor {r['floor']:.3f})")


if __name__ == "__main__":
    main()

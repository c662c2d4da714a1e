"""Is the lifted evidence informative, whatever the readout makes of it? (issue 22)

For the first N trajectories of a dataset, each scanned from its first frame with a `lift`
checkpoint, the final memory's evidence E, the final map logits and the cumulative label.
Per class present: IoU of (logit > 0) and the best IoU of (E_c > threshold) over 39
quantiles of E_c (an upper bound on what a per-class readout could reach: the threshold is
chosen on the same cells). The gap between the two is what `train/calibrate.py` closes.

    python benchmarks/lift_evidence.py --perception-dir DIR [--data runs/data/dev_unseen] [--trajectories 6] [--json]
"""

from __future__ import annotations

import argparse
import json

import jax
import jax.numpy as jnp
import numpy as np

from escape_jax import categories as cat
from escape_jax import mapping
from escape_jax.config import SimConfig
from escape_jax.eval.run_perception import load_perception
from escape_jax.model.lift import class_evidence
from escape_jax.records import TrajectoryDataset, batched_renderer, window_labeller


def per_class(params, mcfg, data: str, n: int, frames: int = 32) -> list[dict]:
    ds = TrajectoryDataset(data)
    sim = SimConfig.default(resolution=mcfg.image_size)
    render, labeller = batched_renderer(sim), window_labeller(sim, mcfg.grid_size, mcfg.cell)
    scan = jax.jit(mapping.scan_episode)
    ev, lo, la = [], [], []
    for i in range(min(n, len(ds))):
        rec = ds[i]
        w = ds.window_arrays([(rec, 0)], min(frames, rec.length + 1), mcfg.grid_size, render,
                             labeller)
        mem, outs = scan(params, mapping.init_memory(params, mcfg, (0.0, 0.0)),
                         jnp.asarray(w["rgb"][0]), jnp.asarray(w["pose"][0]))
        ev.append(np.asarray(class_evidence(mem.evidence, mcfg)).reshape(
            -1, cat.NUM_CLASSES))
        lo.append(np.asarray(outs.map_logits[-1]).reshape(-1, cat.NUM_CLASSES))
        la.append(np.asarray(w["map_label"][0, -1]).reshape(-1, cat.NUM_CLASSES))
    e, logits, y = (np.concatenate(a) for a in (ev, lo, la))
    y = y.astype(bool)
    out = []
    for c in np.nonzero(y.any(0))[0]:
        yc, pred = y[:, c], logits[:, c] > 0
        best, at = 0.0, None
        seen = e[:, c][e[:, c] > 0]
        for th in (np.quantile(seen, np.linspace(0, 1, 41)[1:-1]) if seen.size > 50 else []):
            p = e[:, c] > th
            v = (p & yc).sum() / max(1, (p | yc).sum())
            best, at = (v, th) if v > best else (best, at)
        out.append({"class": cat.CLASSES[c], "label_cells": int(yc.sum()),
                    "iou_logits": float((pred & yc).sum() / max(1, (pred | yc).sum())),
                    "best_iou_evidence": float(best),
                    "threshold": None if at is None else float(at)})
    return sorted(out, key=lambda r: -r["label_cells"])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--perception-dir", required=True, help="an exported lift checkpoint")
    ap.add_argument("--data", default="runs/data/dev_unseen")
    ap.add_argument("--trajectories", type=int, default=6)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    params, mcfg, _ = load_perception(a.perception_dir)
    if not mcfg.lift:
        raise SystemExit(f"{a.perception_dir}: not a lift checkpoint")
    rows = per_class(params, mcfg, a.data, a.trajectories)
    summary = {"name": "lift_evidence", "classes": len(rows),
               "miou_logits": float(np.mean([r["iou_logits"] for r in rows])),
               "miou_best_evidence_threshold": float(np.mean([r["best_iou_evidence"] for r in rows]))}
    if a.json:
        print(json.dumps({**summary, "per_class": rows}))
        return
    for r in rows[:25]:
        print(f"{r['class']:16s} {r['label_cells']:5d} cells  logits {r['iou_logits']:.3f}  "
              f"best E threshold {r['best_iou_evidence']:.3f} at {r['threshold']}")
    print(json.dumps(summary))


if __name__ == "__main__":
    main()

"""Does a cell need more than one frame's word? (issue 22: the map's precision)

The FILM-style map (and the memory's running maximum) keeps every class any single frame
ever lifted into a cell; over 32 frames that collects each frame's misclassified pixels, and
the map mIoU counts a class predicted where it never occurs as an IoU of 0. This scores the
film source's lifted argmax (`agent.perception.film_frame`, the same checkpoint, the same
frames and label as `escape eval perception --perception film`) under accumulation rules:

* `any`: a class once lifted into a cell stays (the film source with `film_share=0`);
* `n>=K`: lifted into the cell in at least K frames;
* `share>=S`: in at least a share S of the frames that lifted anything into the cell (the
  film source with `film_share=S`).

Floor is kept only where no other class passes, as in the label. One line per rule.

    python benchmarks/map_votes.py [--perception-dir DIR] [--data runs/data/dev_unseen] [--trajectories 40] [--control black] [--json]
"""

from __future__ import annotations

import argparse
import json

import jax
import jax.numpy as jnp
import numpy as np

from escape_jax import categories as cat
from escape_jax.agent.perception import film_frame, film_fresh, film_lift
from escape_jax.config import SimConfig
from escape_jax.eval.perception import _miou, group_scores
from escape_jax.eval.run_perception import load_perception
from escape_jax.records import TrajectoryDataset, batched_renderer, window_labeller
from escape_jax.sim.labels import floor_where_alone
from escape_jax.train.augment import black_frames

RULES = (("any", 1, 0.0), ("n>=2", 2, 0.0), ("share>=0.25", 1, 0.25), ("share>=0.34", 1, 0.34),
         ("share>=0.5", 1, 0.5), ("share>=0.67", 1, 0.67))


def make_run(mcfg, sim: SimConfig):
    need = jnp.asarray([r[1] for r in RULES])
    share = jnp.asarray([r[2] for r in RULES])

    def run(params, rgb, pose, map_label, valid):
        def body(m, xs):
            frame, p, ml, ok = xs
            _, semantic, lifted, depth = film_frame(params, mcfg, frame, sim.resolution)
            m = film_lift(m, semantic, lifted & ok, depth, p, sim, mcfg.cell)
            frac = m.hits / jnp.maximum(m.looks, 1)[..., None]
            pred = floor_where_alone((m.hits[None] >= need[:, None, None, None])
                                     & (frac[None] >= share[:, None, None, None]))
            return m, (jnp.sum(pred & ml, (1, 2)) * ok, jnp.sum(pred | ml, (1, 2)) * ok,
                       jnp.sum(ml, (0, 1)) * ok)

        _, sums = jax.lax.scan(body, film_fresh(mcfg.grid_size), (rgb, pose, map_label, valid))
        return jax.tree.map(lambda x: x.sum(0), sums)

    return jax.jit(run)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--perception-dir", default=None, help="default: the shipped film_cpu")
    ap.add_argument("--data", default="runs/data/dev_unseen")
    ap.add_argument("--trajectories", type=int, default=40)
    ap.add_argument("--frames", type=int, default=32)
    ap.add_argument("--control", choices=("none", "black"), default="none")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    params, mcfg, meta = load_perception(a.perception_dir, "film")
    sim = SimConfig.default(resolution=mcfg.image_size)
    ds = TrajectoryDataset(a.data)
    render, labeller = batched_renderer(sim), window_labeller(sim, mcfg.grid_size, mcfg.cell)
    run = make_run(mcfg, sim)
    k = cat.NUM_CLASSES
    acc = [np.zeros((len(RULES), k)), np.zeros((len(RULES), k)), np.zeros(k)]
    n = min(a.trajectories, len(ds))
    for i in range(n):
        rec = ds[i]
        w = ds.window_arrays([(rec, 0)], a.frames, mcfg.grid_size, render, labeller)
        w = black_frames(w) if a.control == "black" else w
        valid = np.arange(a.frames) < min(a.frames, rec.length + 1)
        sums = run(params, w["rgb"][0], w["pose"][0], w["map_label"][0], valid)
        for x, s in zip(acc, sums):
            x += np.asarray(s, np.float64)
    for r, (name, _, _) in enumerate(RULES):
        inter, union = acc[0][r], acc[1][r]
        row = {"rule": name, "map_miou": _miou(inter, union),
               "floor_iou": float(inter[cat.FLOOR_CLASS] / max(1.0, union[cat.FLOOR_CLASS])),
               "classes_scored": int((union > 0).sum()),
               "classes_labelled": int((acc[2] > 0).sum()),
               **group_scores(inter, union, acc[2]), "n": n, "frames": a.frames,
               "control": a.control, "checkpoint": meta.get("name", a.perception_dir)}
        print(json.dumps(row) if a.json else
              f"{name:18s} map mIoU {row['map_miou']:.4f}  Floor {row['floor_iou']:.3f}  "
              f"classes scored {row['classes_scored']} (labelled {row['classes_labelled']})  "
              f"small {row['map_miou_small']:.4f}/{row['map_recall_small']:.3f}  "
              f"furniture {row['map_miou_large']:.3f}/{row['map_recall_large']:.3f}")


if __name__ == "__main__":
    main()

"""Does the 2D side see a small object, and from how close? Per object instance in view.

The learned agent's "object not found" episodes are mostly kitchens whose target (a knife, a
spoon, an apple) is in view for hundreds of steps while its best map probability stays near
0.04. The map reads each pixel's class from the 2D side (`agent.perception.film_frame`: the
class vectors scoring the frame's features; the splat takes the winning class), so this
scores that side alone: on the first `--trajectories` trajectories x `--frames` frames of
`--data`, each instance of a small (pickupable) class in view, binned by its pixel area at
the 128 px input (the shipped model's; an input of another `--image-size` bins each area
scaled to 128 px so rows compare), counts as

* `won`: at least `--share` of its pixels have its class as their likeliest (what lift_winner
  and the film source lift);
* `fired`: at least `--share` of its pixels have its class's logit > 0 (what the film and
  static masks hold).

    python benchmarks/small_objects.py [--perception-dir DIR] [--data runs/data/dev_unseen]
        [--image-size N] [--json]
"""

from __future__ import annotations

import argparse
import dataclasses
import json

import jax
import jax.numpy as jnp
import numpy as np

from escape_jax import categories as cat
from escape_jax.agent.perception import film_frame
from escape_jax.config import SimConfig
from escape_jax.eval.run_perception import load_perception
from escape_jax.records import TrajectoryDataset, batched_renderer

AREAS = (0, 8, 32, 128, 512)          # pixel-area bins at a 128 px input
SMALL = np.array([c in cat.PICKUPABLE for c in cat.CLASSES])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--perception-dir", default=None, help="default: the shipped perception_cpu")
    ap.add_argument("--data", default="runs/data/dev_unseen")
    ap.add_argument("--trajectories", type=int, default=40)
    ap.add_argument("--frames", type=int, default=32)
    ap.add_argument("--share", type=float, default=0.25)
    ap.add_argument("--image-size", type=int, default=None,
                    help="model input (and render) size; default: the checkpoint's")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    params, mcfg, meta = load_perception(a.perception_dir)
    if a.image_size:
        mcfg = dataclasses.replace(mcfg, image_size=a.image_size)
    size = mcfg.image_size
    sim = SimConfig.default(resolution=size)
    ds = TrajectoryDataset(a.data)
    render = batched_renderer(sim)
    frame_2d = jax.jit(jax.vmap(lambda rgb: film_frame(params, mcfg, rgb, size)[:2]))
    counts = np.zeros((len(AREAS), 3))           # per area bin: instances, won, fired
    by_class: dict[str, np.ndarray] = {}
    n = min(a.trajectories, len(ds))
    for i in range(n):
        rec = ds[i]
        w = ds.window_arrays([(rec, 0)], a.frames, mcfg.grid_size, render, maps=False)
        last = min(a.frames, rec.length + 1)
        logits, semantic = (np.asarray(x) for x in frame_2d(jnp.asarray(w["rgb"][0])))  # one shape
        for t in range(last):
            inst, sem = w["instance"][0][t], w["semantic"][0][t]
            for k in np.unique(inst[inst >= 0]):
                on = inst == k
                c = int(np.bincount(sem[on]).argmax())
                if not SMALL[c]:
                    continue
                area = on.sum() * (128 / size) ** 2
                b = int(np.searchsorted(AREAS, area, side="right")) - 1
                won = float((semantic[t][on] == c).mean() >= a.share)
                fired = float((logits[t, c][on] > 0).mean() >= a.share)
                counts[b] += (1, won, fired)
                row = by_class.setdefault(cat.CLASSES[c], np.zeros(4))
                row += (1, won, fired, area)
    name = meta.get("name", a.perception_dir or "perception_cpu")
    rows = []
    for b, lo in enumerate(AREAS):
        hi = AREAS[b + 1] if b + 1 < len(AREAS) else None
        k, won, fired = counts[b]
        rows.append({"area_px": f"{lo}-{hi}" if hi else f">={lo}", "instances": int(k),
                     "won": won / max(k, 1), "fired": fired / max(k, 1)})
    for c, (k, won, fired, area) in sorted(by_class.items(), key=lambda x: -x[1][0]):
        rows.append({"class": c, "instances": int(k), "won": won / k, "fired": fired / k,
                     "mean_area_px": area / k})
    for r in rows:
        r.update(checkpoint=name, n=n, frames=a.frames, size=size, data=a.data)
        print(json.dumps(r) if a.json else
              "  ".join(f"{k}={v:.3f}" if isinstance(v, float) else f"{k}={v}"
                        for k, v in r.items() if k not in ("data", "frames", "n", "checkpoint")))


if __name__ == "__main__":
    main()

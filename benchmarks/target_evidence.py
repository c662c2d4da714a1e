"""Where the policy could find a small target: the memory's map against its own lifted evidence.

The map the policy reads is the lift readout's per-class affine reading of the memory's
evidence plus the map head (model/lift.py); `--target-evidence` also reads the evidence
itself (`model.lift.class_evidence`, in [0, 1]) for the asked classes. On the first
`--trajectories` trajectories x `--frames` frames of `--data`, the memory scanned from the
first frame as in an episode, at the last frame, per pickupable class the label holds: found
when the map's probability (or the evidence, or the running maximum without the share)
passes `--t` on one of its labelled cells; and per trajectory the pickupable classes the
label lacks that pass it somewhere (false targets).

    python benchmarks/target_evidence.py [--perception-dir DIR] [--data runs/data/dev_unseen] [--json]
"""

from __future__ import annotations

import argparse
import collections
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

READS = ("map", "evidence", "evidence_max")


def make_run(params, mcfg):
    @jax.jit
    def run(rgb, pose, valid):
        def body(carry, xs):             # the carry keeps the last valid frame's map only
            frame, p, ok = xs
            new, out = mapping.mapping_step(params, carry[0],
                                            mapping.Observation(rgb=frame, pose=p))
            now = (new, jax.nn.sigmoid(out.map_logits))
            return jax.tree.map(lambda a, b: jnp.where(ok, a, b), now, carry), None

        mem = mapping.init_memory(params, mcfg, (0.0, 0.0))
        k, g = mcfg.num_classes, mcfg.grid_size
        (mem, probs), _ = jax.lax.scan(body, (mem, jnp.zeros((g, g, k))), (rgb, pose, valid))
        return probs, class_evidence(mem.evidence, mcfg), mem.evidence[..., :k]

    return run


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--perception-dir", default=None, help="default: the shipped perception_cpu")
    ap.add_argument("--data", default="runs/data/dev_unseen")
    ap.add_argument("--trajectories", type=int, default=40)
    ap.add_argument("--frames", type=int, default=48)
    ap.add_argument("--t", type=float, default=0.3, help="the policy's target_threshold")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    params, mcfg, meta = load_perception(a.perception_dir)
    if not mcfg.lift:
        raise SystemExit("this checkpoint has no lifted evidence (lift=False)")
    sim = SimConfig.default(resolution=mcfg.image_size)
    ds = TrajectoryDataset(a.data)
    render, labeller = batched_renderer(sim), window_labeller(sim, mcfg.grid_size, mcfg.cell)
    run = make_run(params, mcfg)
    small = [c for c in range(cat.NUM_CLASSES) if cat.CLASSES[c] in cat.PICKUPABLE]
    found = collections.defaultdict(list)        # class -> [(map, evidence, max) found]
    false = np.zeros(len(READS))
    n = min(a.trajectories, len(ds))
    for i in range(n):
        rec = ds[i]
        w = ds.window_arrays([(rec, 0)], a.frames, mcfg.grid_size, render, labeller)
        last = min(a.frames, rec.length + 1)
        reads = [np.asarray(x) for x in run(w["rgb"][0], w["pose"][0], np.arange(a.frames) < last)]
        label = np.asarray(w["map_label"][0][last - 1])
        for c in small:
            on = label[..., c]
            if on.any():
                found[cat.CLASSES[c]].append([float(r[..., c][on].max() >= a.t) for r in reads])
            else:
                false += [float(r[..., c].max() >= a.t) for r in reads]
    every = np.array([v for rows in found.values() for v in rows])
    name = meta.get("name", a.perception_dir or "perception_cpu")
    rows = [{"read": r, "found": float(every[:, j].mean()), "false_per_trajectory": false[j] / n,
             "classes": len(every)} for j, r in enumerate(READS)]
    for c, v in sorted(found.items(), key=lambda x: -len(x[1])):
        v = np.array(v)
        rows.append({"class": c, "labelled": len(v),
                     **{f"found_{r}": float(v[:, j].mean()) for j, r in enumerate(READS)}})
    for r in rows:
        r.update(checkpoint=name, n=n, frames=a.frames, t=a.t, data=a.data)
        print(json.dumps(r) if a.json else
              "  ".join(f"{k}={v:.3f}" if isinstance(v, float) else f"{k}={v}"
                        for k, v in r.items() if k not in ("data", "frames", "n", "checkpoint")))


if __name__ == "__main__":
    main()

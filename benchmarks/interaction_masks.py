"""Do the interaction masks pick the object the expert acted on? A measure of masks for the agent.

Image mIoU scores a mask's pixels; the agent needs the simulator to resolve its mask to the
right object (`sim.actions.resolve_mask`: the top-IoU interactable instance, ALFRED's rule).
For every interaction of the expert in the first `--limit` trajectories of a dataset, the
memory is scanned from the trajectory's first frame up to that step (300-pixel frames, as in
an episode), the mask of the target's class is taken at the step, and the benchmark counts
how often it resolves to the expert's object (`object`) or to one of the target's class
(`class`), for these masks:

* `memory>T`: memory-driven grounding's logits above T (the agent uses T = 0), whole;
* `memory>T part`: the largest connected part of it, as the policy acts on it;
* `pixels>T part`: the 2D class vectors' own logits (`Grounding.class_logits`, what the film
  source interacts with), largest part;
* `true part`: the true semantic mask's largest part, the ceiling of "largest part" itself.

A step whose mask is empty counts as a miss. Figures of 2026-12-24 are in docs/agent.md.

    python benchmarks/interaction_masks.py --data runs/data/dev_unseen [--limit 20]
        [--perception-dir DIR] [--json]
"""

from __future__ import annotations

import argparse
import json

import cv2
import jax
import jax.numpy as jnp
import numpy as np

from escape_jax import categories as cat
from escape_jax import mapping
from escape_jax.config import SimConfig
from escape_jax.eval.run_perception import load_perception
from escape_jax.model.esm import EpisodicSpatialMemory
from escape_jax.model.heads import upsample
from escape_jax.records import TrajectoryDataset, batched_renderer
from escape_jax.sim import actions as act

THRESHOLDS = (0.0, 1.0, 2.0, 4.0)


def largest_part(mask: np.ndarray) -> np.ndarray:
    n, labels, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8), 8)
    if n < 2:
        return mask
    return labels == 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))


def make_scan(mcfg, size: int):
    """Jitted (params, rgb[T], pose[T], class[T]) -> (memory logits f32[T, S, S], pixel
    logits f32[T, S, S]) of each step's class after that step's frame."""
    net = EpisodicSpatialMemory(mcfg)

    def run(params, rgb, pose, cls):
        def body(mem, xs):
            frame, p, c = xs
            mem, out = mapping.mapping_step(params, mem, mapping.Observation(rgb=frame, pose=p))
            ground = mapping.grounding(params, mem, out, c[None], size=size)[0]
            pix = net.apply(params, out.feat2d, method=lambda m, f: m.grounder.class_logits(f))
            return mem, (ground, upsample(pix[..., c][..., None], (size, size))[..., 0])

        return jax.lax.scan(body, mapping.init_memory(params, mcfg), (rgb, pose, cls))[1]

    return jax.jit(run)


def evaluate(data: str, limit: int, perception_dir=None) -> dict:
    params, mcfg, meta = load_perception(perception_dir)
    sim = SimConfig()
    render = batched_renderer(sim)
    scan = make_scan(mcfg, sim.resolution)
    resolve = jax.jit(act.resolve_mask)
    class_of = np.asarray(cat.type_tables()["class_of"])
    ds = TrajectoryDataset(data)
    hits: dict[str, list[int]] = {}
    steps = 0
    for i in range(min(limit, len(ds))):
        rec = ds[i]
        acts = [t for t in range(rec.length)
                if act.Action(int(rec.action[t])) in act.INTERACTIVE and rec.target[t] >= 0]
        if not acts:
            continue
        last = acts[-1] + 1
        states = [rec.state(t) for t in range(last)]
        frames = render(jax.tree.map(lambda *x: jnp.stack(x), *states))
        start = rec.dynamic["agent_xz"][0]
        pose = np.array([[*(rec.dynamic["agent_xz"][t] - start), rec.dynamic["yaw"][t],
                          rec.dynamic["horizon"][t]] for t in range(last)], np.float32)
        obj_type = np.asarray(rec.scene["obj_type"])
        cls = np.zeros(last, np.int32)
        for t in acts:
            cls[t] = class_of[obj_type[rec.target[t]]]
        memory, pixels = (np.asarray(x) for x in scan(params, frames.rgb, jnp.asarray(pose),
                                                      jnp.asarray(cls)))
        for t in acts:
            instance = frames.instance[t]
            target = int(rec.target[t])
            masks = {"true part": largest_part(np.asarray(frames.semantic[t]) == cls[t])}
            for thr in THRESHOLDS:
                whole = memory[t] > thr
                masks[f"memory>{thr:g}"] = whole
                masks[f"memory>{thr:g} part"] = largest_part(whole)
                masks[f"pixels>{thr:g} part"] = largest_part(pixels[t] > thr)
            for name, m in masks.items():
                idx, found = resolve(states[t], jnp.asarray(m), instance)
                idx, found = int(idx), bool(found) and m.any()
                same_class = found and class_of[obj_type[idx]] == cls[t]
                hits.setdefault(name, [0, 0])
                hits[name][0] += found and idx == target
                hits[name][1] += same_class
            steps += 1
    return {"checkpoint": meta.get("name", str(perception_dir)), "data": data,
            "trajectories": min(limit, len(ds)), "interactions": steps,
            "masks": {k: {"object": v[0] / max(steps, 1), "class": v[1] / max(steps, 1)}
                      for k, v in hits.items()}}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", required=True)
    ap.add_argument("--limit", type=int, default=20)
    ap.add_argument("--perception-dir", default=None)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    r = evaluate(a.data, a.limit, a.perception_dir)
    if a.json:
        print(json.dumps(r))
        return
    print(f"{r['checkpoint']}: {r['interactions']} interactions of {r['trajectories']} "
          f"trajectories in {r['data']}")
    for name, v in r["masks"].items():
        print(f"  {name:18s} object {v['object']:.3f}  class {v['class']:.3f}")


if __name__ == "__main__":
    main()

"""What the policy reads off a checkpoint's map: navigable cells and where targets appear.

The map mIoU scores classes at probability 0.5; the policy reads the map differently
(agent/perception.View, agent/policy.py): a cell is navigable when Floor is its only class
above 0.5, and a target appears where its class's probability passes `target_threshold`
(0.3). On the first `--trajectories` trajectories x `--frames` frames of `--data`, with the
memory scanned from the first frame as in an episode, this scores per frame against the
cumulative map label (cells the label holds nothing in are left out):

* `nav_precision`: of the predicted navigable cells the label knows, the share it calls Floor
  alone; `obstacle_as_nav`: of the label's obstacle cells, the share predicted navigable (a
  MoveAhead into one fails); `nav_recall`: of the label's Floor cells, the share predicted
  navigable; for a cell being an obstacle when some other class passes `obstacle_t`;
* at the last frame, per (trajectory, class the label holds but Floor): `target_found` its
  probability passes `target_t` on a cell the label gives it, `best_near` its likeliest
  cell lies within 1 m of one, and `false_targets` the classes the label lacks whose
  probability passes `target_t` somewhere, per trajectory.

    python benchmarks/agent_map.py [--perception-dir DIR] [--data runs/data/dev_unseen] [--json]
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
from escape_jax.records import TrajectoryDataset, batched_renderer, window_labeller

OBSTACLE_T = (0.5, 0.4, 0.3, 0.2)
TARGET_T = (0.3, 0.2, 0.1)


def make_run(mcfg):
    f = cat.FLOOR_CLASS
    obs_t = jnp.asarray(OBSTACLE_T)

    def run(params, rgb, pose, map_label, valid):
        def body(mem, xs):
            frame, p, lab, ok = xs
            mem, out = mapping.mapping_step(params, mem, mapping.Observation(rgb=frame, pose=p))
            probs = jax.nn.sigmoid(out.map_logits)
            others = jnp.max(probs.at[..., f].set(0.0), -1)
            nav = (probs[..., f] > 0.5)[None] & (others[None] <= obs_t[:, None, None])
            lab_obst = jnp.any(lab.at[..., f].set(False), -1)
            lab_nav, known = lab[..., f] & ~lab_obst, jnp.any(lab, -1)
            sums = jnp.stack([jnp.sum(nav & known, (1, 2)), jnp.sum(nav & lab_nav, (1, 2)),
                              jnp.sum(nav & lab_obst, (1, 2)),
                              jnp.broadcast_to(jnp.sum(lab_obst), obs_t.shape),
                              jnp.broadcast_to(jnp.sum(lab_nav), obs_t.shape)], -1)
            return mem, (sums * ok, probs)

        mem = mapping.init_memory(params, mcfg, (0.0, 0.0))
        _, (sums, probs) = jax.lax.scan(body, mem, (rgb, pose, map_label, valid))
        return sums.sum(0), probs[jnp.sum(valid) - 1]

    return jax.jit(run)


def target_scores(probs: np.ndarray, label: np.ndarray, cell: float) -> np.ndarray:
    """One trajectory's last frame: [labelled classes found at each TARGET_T..., labelled
    classes whose likeliest cell is within 1 m of theirs, unlabelled classes passing each
    TARGET_T..., labelled classes] (Floor left out)."""
    g = label.shape[0]
    ix, iz = np.meshgrid(np.arange(g), np.arange(g), indexing="ij")
    present = [c for c in range(cat.NUM_CLASSES) if c != cat.FLOOR_CLASS and label[..., c].any()]
    found = np.zeros(len(TARGET_T))
    near = 0
    for c in present:
        on = label[..., c]
        found += [float(probs[..., c][on].max() >= t) for t in TARGET_T]
        bx, bz = np.unravel_index(np.argmax(probs[..., c]), (g, g))
        near += float(np.min(np.hypot(ix[on] - bx, iz[on] - bz)) * cell <= 1.0)
    absent = [c for c in range(cat.NUM_CLASSES) if c != cat.FLOOR_CLASS and not label[..., c].any()]
    false = [float(sum(probs[..., c].max() >= t for c in absent)) for t in TARGET_T]
    return np.array([*found, near, *false, len(present)])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--perception-dir", default=None, help="default: the shipped perception_cpu")
    ap.add_argument("--data", default="runs/data/dev_unseen")
    ap.add_argument("--trajectories", type=int, default=40)
    ap.add_argument("--frames", type=int, default=48)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    params, mcfg, meta = load_perception(a.perception_dir)
    sim = SimConfig.default(resolution=mcfg.image_size)
    ds = TrajectoryDataset(a.data)
    render, labeller = batched_renderer(sim), window_labeller(sim, mcfg.grid_size, mcfg.cell)
    run = make_run(mcfg)
    nav, tgt = np.zeros((len(OBSTACLE_T), 5)), np.zeros(2 * len(TARGET_T) + 2)
    n = min(a.trajectories, len(ds))
    for i in range(n):
        rec = ds[i]
        w = ds.window_arrays([(rec, 0)], a.frames, mcfg.grid_size, render, labeller)
        last = min(a.frames, rec.length + 1)
        valid = np.arange(a.frames) < last
        sums, probs = run(params, w["rgb"][0], w["pose"][0], w["map_label"][0], valid)
        nav += np.asarray(sums, np.float64)
        tgt += target_scores(np.asarray(probs), np.asarray(w["map_label"][0][last - 1]), mcfg.cell)
    name = meta.get("name", a.perception_dir or "perception_cpu")
    rows = [{"obstacle_t": t, "nav_precision": r[1] / max(r[0], 1),
             "obstacle_as_nav": r[2] / max(r[3], 1), "nav_recall": r[1] / max(r[4], 1)}
            for t, r in zip(OBSTACLE_T, nav)]
    nt = len(TARGET_T)
    rows += [{"target_t": t, "target_found": tgt[j] / max(tgt[-1], 1),
              "false_targets": tgt[nt + 1 + j] / n} for j, t in enumerate(TARGET_T)]
    rows += [{"best_near": tgt[nt] / max(tgt[-1], 1), "classes": int(tgt[-1])}]
    for r in rows:
        r.update(checkpoint=name, n=n, frames=a.frames, data=a.data)
        print(json.dumps(r) if a.json else
              "  ".join(f"{k}={v:.3f}" if isinstance(v, float) else f"{k}={v}"
                        for k, v in r.items() if k not in ("data", "frames", "n")))


if __name__ == "__main__":
    main()

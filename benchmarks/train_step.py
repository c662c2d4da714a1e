"""Frames per second of the jitted perception train step, per preset and batch size.

The real `train_step` (vmap over episodes, lax.scan over the window, value_and_grad, AdamW) on
random frames and labels of the right shapes; data loading is excluded. `--objective image`
times the single-frame image pretraining step instead (a batch is `batch` frames); `--map-set
KEY=VALUE` overrides a field of the mapping preset (the shipped model's:
`--map-set depth_bins=16 --map-set depth_max=8 --map-set fine_masks=true --map-set lift=true`,
with `ome_ring=0.25 ome_anchor_prior=3`). JSON lines
with --json: {"name": "train_step_frames_per_s", "preset": ..., "objective": ..., "batch": ...,
"window": ..., "value": ...}.
"""

from __future__ import annotations

import argparse
import json
import time

import jax
import jax.numpy as jnp
import numpy as np

from escape_jax.config import parse_overrides
from escape_jax.model.config import MappingConfig
from escape_jax.train.config import PerceptionTrainConfig
from escape_jax.train.perception import compiled_step, init_state


def fake_batch(m: MappingConfig, t: PerceptionTrainConfig, batch: int, seed: int = 0) -> dict:
    rng = np.random.default_rng(seed)
    b, w, s, g = batch, t.window, m.image_size, m.grid_size
    return {"rgb": rng.integers(0, 255, (b, w, s, s, 3), dtype=np.uint8),
            "pose": np.zeros((b, w, 4), np.float32) + np.array([0, 0, 90, 30], np.float32),
            "map_label": rng.random((b, w, g, g, 87)) < 0.01,
            "semantic": rng.integers(0, 87, (b, w, s, s)).astype(np.int32),
            "classes": rng.integers(0, 87, (b, w, t.classes_per_frame)).astype(np.int32),
            "depth": rng.uniform(0.5, 6.0, (b, w, s, s)).astype(np.float32)}


def measure(preset: str, batch: int, iters: int, objective: str = "joint",
            map_sets: dict | None = None) -> dict:
    sets = {"class_embed": True, **(map_sets or {})} if objective == "image" else map_sets or {}
    m = MappingConfig.preset(preset, **sets)
    t = PerceptionTrainConfig.cpu(mapping=preset, batch=batch, objective=objective)
    step, tx = compiled_step(m, t)
    state = init_state(m, t, tx)
    data = fake_batch(m, t, batch)
    if objective == "image":
        data = {k: data[k][:, 0] for k in ("rgb", "semantic", "depth")}
    frames = batch * (1 if objective == "image" else t.window)
    data = jax.tree.map(jnp.asarray, data)
    t0 = time.perf_counter()
    state, met = step(state, data)
    jax.block_until_ready(met)
    compile_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    for _ in range(iters):
        state, met = step(state, data)
    jax.block_until_ready(met)
    dt = (time.perf_counter() - t0) / iters
    return {"name": "train_step_frames_per_s", "preset": preset, "objective": objective,
            "batch": batch, "window": 1 if objective == "image" else t.window,
            "map_set": map_sets or {},
            "value": frames / dt, "unit": "frames/s",
            "step_s": dt, "compile_s": compile_s, "devices": jax.device_count()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--presets", default="tiny,cpu")
    ap.add_argument("--batches", default="1,4")
    ap.add_argument("--iters", type=int, default=3)
    ap.add_argument("--objective", default="joint", choices=("joint", "image"))
    ap.add_argument("--map-set", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    sets = parse_overrides(MappingConfig, a.map_set)
    for p in a.presets.split(","):
        for b in map(int, a.batches.split(",")):
            r = measure(p, b, a.iters, a.objective, sets)
            print(json.dumps(r) if a.json else
                  f"{p:6s} batch {b:3d}: {r['value']:8.2f} frames/s "
                  f"({r['step_s']:.3f} s/step, compile {r['compile_s']:.1f} s)", flush=True)


if __name__ == "__main__":
    main()

"""Latency of one exported checkpoint's jitted `mapping_step` at B = 1, as the agent runs it.

The checkpoint's own config and parameters (switches such as `lift_heights` included), 8
random frames at 8 poses looked around, 3 rounds after one warm-up step; median and p90 ms.
Run it on a quiet machine; the folders are timed in the order given, so pass the baseline
twice (first and last) to see the drift.

    python benchmarks/checkpoint_step.py [DIR ...] [--json]   (default: the shipped perception_cpu)
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import jax
import numpy as np

from escape_jax import mapping
from escape_jax.eval.run_perception import load_perception


def time_checkpoint(path, rounds: int = 3) -> dict:
    params, mcfg, meta = load_perception(path)
    rng = np.random.default_rng(0)
    obs = [mapping.observation(rng.integers(0, 255, (mcfg.image_size, mcfg.image_size, 3),
                                            np.uint8), 0.1 * i, 0.0, 30.0 * i, 30.0)
           for i in range(8)]
    mem, out = mapping.mapping_step(params, mapping.init_memory(params, mcfg), obs[0])
    jax.block_until_ready(out.map_logits)
    ts = []
    for _ in range(rounds):
        for ob in obs:
            t = time.perf_counter()
            mem, out = mapping.mapping_step(params, mem, ob)
            jax.block_until_ready(out.map_logits)
            ts.append(time.perf_counter() - t)
    ts.sort()
    return {"name": "checkpoint_step_ms", "checkpoint": meta.get("name", str(path)),
            "median": 1e3 * statistics.median(ts), "p90": 1e3 * ts[int(0.9 * len(ts))],
            "frames": len(ts)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("dirs", nargs="*", default=[None], help="exported perception folders")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    for d in a.dirs:
        r = time_checkpoint(d)
        print(json.dumps(r) if a.json else
              f"{r['checkpoint']}: median {r['median']:.1f} ms, p90 {r['p90']:.1f} ms")


if __name__ == "__main__":
    main()

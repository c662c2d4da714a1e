"""Throughput of the batched episode evaluator: episodes per hour and agent steps per second.

The real path (`eval.episodes.run`: batched render, action step and perception, the policy per
episode in Python) on the same valid_seen episodes for each batch size B, after a warm-up run
of B episodes that compiles everything (excluded). ALFRED's own parameters stand in for the
parser (`language=oracle`) so that only the agent is timed. JSON lines with --json:
{"name": "evaluate_throughput", "perception": ..., "batch": B, "episodes": N,
 "episodes_per_hour": ..., "steps_per_s": ..., "seconds": ...}.

    python benchmarks/evaluate.py --perception oracle --batches 1,4,16 --episodes 32 --json
"""

from __future__ import annotations

import argparse
import json
import time

from escape_jax.agent import perception as P
from escape_jax.eval import episodes as E


def measure(source, specs, sim, batch: int, warm) -> dict:
    E.run(warm, source, language="oracle", batch=batch, sim_cfg=sim)          # compiles
    t0 = time.perf_counter()
    lines = E.run(specs, source, language="oracle", batch=batch, sim_cfg=sim)
    dt = time.perf_counter() - t0
    steps = sum(l["steps"] for l in lines)
    return {"name": "evaluate_throughput", "perception": source.name, "batch": batch,
            "episodes": len(lines), "episodes_per_hour": round(3600 * len(lines) / dt, 1),
            "steps_per_s": round(steps / dt, 2), "steps": steps, "seconds": round(dt, 1),
            "sr": sum(l["success"] for l in lines) / len(lines)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--perception", default="oracle", choices=P.SOURCES)
    ap.add_argument("--batches", default="1,4,16")
    ap.add_argument("--episodes", type=int, default=32)
    ap.add_argument("--split", default="valid_seen")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    specs, sim = E.alfred_specs(a.split)
    chosen = E.select(specs, a.episodes)
    source = P.load(a.perception, sim)
    for b in (int(v) for v in a.batches.split(",")):
        warm = E.select(specs, b + a.episodes)[-b:]              # other episodes, same sizes
        r = measure(source, chosen, sim, b, warm)
        print(json.dumps(r) if a.json else
              f"B={b:3d}: {r['episodes_per_hour']:8.1f} episodes/h, {r['steps_per_s']:7.2f} "
              f"steps/s ({r['episodes']} episodes, {r['seconds']} s)", flush=True)


if __name__ == "__main__":
    main()

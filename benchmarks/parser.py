"""Instruction-parser throughput: instructions per second, batched and jitted (JSON lines).

Two figures per mode and batch size: the jitted model + constrained decoding alone on token ids
(`parser_model_throughput`), and end to end from text through tokenizer, model and templates
(`parser_parse_throughput`). Inputs are real valid_seen annotations.

    python benchmarks/parser.py [--batch 1 64 256] [--repeats 5] [--parser-dir DIR]
"""

from __future__ import annotations

import argparse
import json
import platform
import time

import jax
import numpy as np

from escape_jax.alfred.data import episodes, load_trajectories
from escape_jax.language.api import parse_many
from escape_jax.language.bundle import shipped


def _time(fn, repeats: int) -> float:
    fn()  # compile / warm up
    best = float("inf")
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--batch", type=int, nargs="+", default=[1, 64, 256])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--parser-dir", default=None)
    args = ap.parse_args(argv)
    eps = episodes(load_trajectories("valid_seen"))
    device = f"{jax.devices()[0].platform} ({platform.processor() or platform.machine()})"
    for mode in ("goal", "goal+steps"):
        bundle = shipped(mode, args.parser_dir)
        for b in args.batch:
            sub = [eps[i % len(eps)] for i in range(b)]
            goals = [e.goal for e in sub]
            steps = [list(e.steps) if mode == "goal+steps" else None for e in sub]
            ids = bundle.encode(goals, steps)
            model = _time(lambda: bundle.predict_ids(ids), args.repeats)
            full = _time(lambda: parse_many(goals, steps, parser_dir=args.parser_dir),
                         args.repeats)
            common = {"mode": mode, "batch": b, "tokens": int(ids.shape[1]), "device": device}
            print(json.dumps({"name": "parser_model_throughput", "value": b / model,
                              "unit": "instructions/s", **common}))
            print(json.dumps({"name": "parser_parse_throughput", "value": b / full,
                              "unit": "instructions/s", **common}))
        print(json.dumps({"name": "parser_params", "mode": mode, "unit": "count",
                          "value": int(sum(np.prod(x.shape) for m in getattr(bundle, "members",
                                                                                 (bundle,))
                                           for x in jax.tree_util.tree_leaves(m.params)))}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

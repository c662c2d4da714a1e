"""Forward and forward+backward time of deformable sampling, gather vs dense, at the cpu preset's
shapes: OME (4000 queries, 4 heads x 16, levels 16x16/8x8/4x4, 8 points) and MRU (2 slots of
10,000 queries over the 100x100 memory, 4 points; gather only, the dense matrix is too big).
JSON lines with --json: {"name": "deform_attn_ms", "case", "sampler", "pass", "value"}.
"""

from __future__ import annotations

import argparse
import json
import time

import jax

from escape_jax.model.deform_attn import ms_deform_attn, ms_deform_attn_dense

CASES = {"ome": (1, ((16, 16), (8, 8), (4, 4)), 4000, 8), "mru": (2, ((100, 100),), 10000, 4)}


def _time(fn, args, iters):
    jax.block_until_ready(fn(*args))
    t0 = time.perf_counter()
    for _ in range(iters):
        jax.block_until_ready(fn(*args))
    return (time.perf_counter() - t0) / iters * 1000.0


def measure(case: str, sampler, iters: int) -> dict:
    b, shapes, q, p = CASES[case]
    k = jax.random.split(jax.random.key(0), 3)
    s = sum(h * w for h, w in shapes)
    v = jax.random.normal(k[0], (b, s, 4, 16))
    loc = jax.random.uniform(k[1], (b, q, 4, len(shapes), p, 2))
    a = jax.random.uniform(k[2], (b, q, 4, len(shapes), p))
    fwd = jax.jit(lambda v, l, a: sampler(v, shapes, l, a).sum())
    both = jax.jit(jax.grad(lambda v, l, a: (sampler(v, shapes, l, a) ** 2).sum(), (0, 1, 2)))
    return {"forward": _time(fwd, (v, loc, a), iters),
            "forward+backward": _time(both, (v, loc, a), iters)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--iters", type=int, default=5)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    runs = [("ome", "gather", ms_deform_attn), ("ome", "dense", ms_deform_attn_dense),
            ("mru", "gather", ms_deform_attn)]
    for case, name, fn in runs:
        for pas, ms in measure(case, fn, a.iters).items():
            line = {"name": "deform_attn_ms", "case": case, "sampler": name, "pass": pas,
                    "value": ms, "unit": "ms"}
            print(json.dumps(line) if a.json else f"{case} {name:6s} {pas:16s} {ms:8.1f} ms")


if __name__ == "__main__":
    main()

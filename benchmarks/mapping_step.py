"""Benchmark: per-frame latency of `mapping_step` per preset and batch, against eager PyTorch.

Reports for each (preset, batch): compile time, median and p90 ms per frame, FLOPs per frame
(XLA cost analysis) and the fraction of this CPU's peak they reach, XLA's temp buffer size and
the process's peak RSS. The PyTorch baseline (benchmarks/torch_mapping.py) runs the same
weights on the same inputs; the two are first checked to agree (max abs difference printed),
then timed in the same run, alternating. Both sides cover the whole step after frame
normalisation: backbone, pillar projection, encoder (MRU + OME + FFN), map head and 2D head;
the frame is fed at the model's input size, so no resize is timed.

    python benchmarks/mapping_step.py [--presets tiny,cpu,paper] [--batches 1,8] [--json]
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import resource
import statistics
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from escape_jax import mapping as mp  # noqa: E402
from escape_jax.model.config import MappingConfig  # noqa: E402
from escape_jax.model.esm import normalise_frame  # noqa: E402


def cpu_peak_gflops() -> tuple[float, str]:
    """cores x GHz x f32 flops/cycle (2 FMA units x SIMD lanes x 2 if AVX-512/AVX2 FMA)."""
    info = open("/proc/cpuinfo").read()
    flags = next((ln for ln in info.splitlines() if ln.startswith("flags")), "")
    mhz = [float(ln.split(":")[1]) for ln in info.splitlines() if ln.startswith("cpu MHz")]
    cores = os.cpu_count() or 1
    ghz = (max(mhz) if mhz else 2.0) / 1000.0
    lanes = 16 if "avx512f" in flags else 8 if "avx2" in flags else 4
    per_cycle = 2 * lanes * 2 if "fma" in flags else lanes * 2
    note = f"{cores} cores x {ghz:.2f} GHz x {per_cycle} f32 flops/cycle (2 FMA units x {lanes} lanes x 2)"
    return cores * ghz * per_cycle, note


def timed(fn, iters: int) -> list[float]:
    out = []
    for _ in range(iters):
        t = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t)
    return out


def pick_torch_threads(run, choice: str) -> int:
    """Give eager torch its best thread count: OpenMP barriers collapse on a loaded machine
    (measured here: a tiny conv + GroupNorm took 45 ms with 2 threads, 0.03 ms with 1)."""
    import torch
    options = [1, os.cpu_count() or 1] if choice == "auto" else [int(choice)]
    best, best_t = options[0], float("inf")
    for n in dict.fromkeys(options):
        torch.set_num_threads(n)
        run()
        t = statistics.median(timed(run, 3))
        if t < best_t:
            best, best_t = n, t
    torch.set_num_threads(best)
    return best


def emit(rows, args, **row):
    rows.append(row)
    if args.json:
        print(json.dumps(row), flush=True)
    else:
        extra = {k: v for k, v in row.items() if k not in ("name", "value", "unit")}
        print(f"{row['name']:24s} {row['value']:>12.4g} {row['unit']:10s} {extra}", flush=True)


def inputs(cfg: MappingConfig, batch: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    rgb = rng.integers(0, 256, size=(batch, cfg.image_size, cfg.image_size, 3), dtype=np.uint8)
    poses = np.stack([rng.uniform(-1, 1, batch), rng.uniform(-1, 1, batch),
                      rng.choice([0.0, 90.0, 180.0, 270.0], batch),
                      rng.choice([0.0, 15.0, 30.0, 45.0], batch)], -1).astype(np.float32)
    return jnp.asarray(rgb), jnp.asarray(poses)


def bench_one(name: str, batch: int, iters: int, use_torch: bool, rows, args, peak):
    cfg = MappingConfig.preset(name)
    params = mp.init_params(0, cfg)
    mem1 = mp.init_memory(params, cfg)
    mem = jax.tree.map(lambda x: jnp.broadcast_to(x, (batch,) + x.shape), mem1)
    rgb, poses = inputs(cfg, batch)
    obs = mp.Observation(rgb=rgb, pose=poses)
    step = jax.jit(jax.vmap(mp._mapping_step, in_axes=(None, 0, 0)))
    t0 = time.perf_counter()
    compiled = step.lower(params, mem, obs).compile()
    compile_s = time.perf_counter() - t0
    cost = compiled.cost_analysis()
    cost = cost[0] if isinstance(cost, (list, tuple)) else cost
    flops = float(cost.get("flops", 0.0)) / batch
    temp_mb = compiled.memory_analysis().temp_size_in_bytes / 2 ** 20
    state = {"mem": mem}

    def run_jax():
        new, out = compiled(params, state["mem"], obs)
        jax.block_until_ready(out.map_logits)
        state["mem"] = new

    run_jax()
    tags = dict(preset=name, batch=batch)
    emit(rows, args, name="compile_s", value=compile_s, unit="s", impl="jax", **tags)

    torch_fn = None
    if use_torch:
        import torch

        from benchmarks import torch_mapping as tm
        tp = tm.to_torch(params)
        x = jax.vmap(lambda r: normalise_frame(r, cfg.image_size))(rgb)
        tx = torch.from_numpy(np.asarray(x).transpose(0, 3, 1, 2).copy())
        tpose = torch.from_numpy(np.array(poses))
        torigin = torch.zeros(batch, 2)
        g = cfg.grid_size
        prev = torch.from_numpy(np.asarray(mem.features).reshape(batch, g * g, -1).copy())
        with torch.no_grad():
            tmem, tlogits, tfeat, _ = tm.step(tp, cfg, tx, tpose, torigin, prev)
        jmem, jout = compiled(params, mem, obs)
        diffs = {
            "memory": float(np.abs(np.asarray(jmem.features).reshape(batch, g * g, -1) - tmem.numpy()).max()),
            "map_logits": float(np.abs(np.asarray(jout.map_logits).reshape(batch, g * g, -1) - tlogits.numpy()).max()),
            "feat2d": float(np.abs(np.asarray(jout.feat2d) - tfeat.numpy().transpose(0, 2, 3, 1)).max()),
        }
        emit(rows, args, name="max_abs_diff_vs_torch", value=max(diffs.values()), unit="abs",
             parts=diffs, **tags)
        tstate = {"prev": prev}

        def run_torch():
            with torch.no_grad():
                out = tm.step(tp, cfg, tx, tpose, torigin, tstate["prev"])
            tstate["prev"] = out[0]

        run_torch()
        torch_fn = run_torch
        threads = pick_torch_threads(run_torch, args.torch_threads)
        emit(rows, args, name="torch_threads", value=threads, unit="threads", **tags)

    jt, tt = [], []
    for _ in range(iters):                      # alternate, so load changes hit both sides
        jt += timed(run_jax, 1)
        if torch_fn is not None:
            tt += timed(torch_fn, 1)
    jms = statistics.median(jt) * 1e3 / batch
    emit(rows, args, name="mapping_step_ms", value=jms, unit="ms/frame", impl="jax",
         p90=float(np.percentile(jt, 90)) * 1e3 / batch, iters=iters, **tags)
    emit(rows, args, name="flops_per_frame", value=flops, unit="flop", **tags)
    emit(rows, args, name="fraction_of_peak", value=flops / (jms * 1e-3) / (peak * 1e9),
         unit="fraction", **tags)
    emit(rows, args, name="xla_temp_mb", value=temp_mb, unit="MiB", **tags)
    if tt:
        tms = statistics.median(tt) * 1e3 / batch
        emit(rows, args, name="mapping_step_ms", value=tms, unit="ms/frame", impl="torch",
             p90=float(np.percentile(tt, 90)) * 1e3 / batch, iters=iters, **tags)
        emit(rows, args, name="speedup_vs_torch", value=tms / jms, unit="x", **tags)
    emit(rows, args, name="peak_rss_mb", value=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
         unit="MiB", note="process-wide so far", **tags)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--presets", default="tiny,cpu,paper")
    ap.add_argument("--batches", default="1,8")
    ap.add_argument("--iters", type=int, default=20)
    ap.add_argument("--paper-iters", type=int, default=3, help="iterations for the paper preset")
    ap.add_argument("--no-torch", action="store_true")
    ap.add_argument("--torch-threads", default="auto",
                    help="'auto' = the faster of 1 and all cores, or a number")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    use_torch = not args.no_torch
    if use_torch:
        if importlib.util.find_spec("torch") is None:
            print("torch not installed (pip install '.[bench]'); JAX only", file=sys.stderr)
            use_torch = False
    peak, note = cpu_peak_gflops()
    rows = []
    emit(rows, args, name="cpu_peak_gflops", value=peak, unit="GFLOP/s", note=note)
    for name in args.presets.split(","):
        for batch in [int(b) for b in args.batches.split(",")]:
            if name == "paper" and batch > 1:
                continue                       # batch 1 only: minutes per frame otherwise
            iters = args.paper_iters if name == "paper" else args.iters
            bench_one(name, batch, iters, use_torch, rows, args, peak)
    return rows


if __name__ == "__main__":
    main()

"""Renderer throughput: frames/s of the jitted, vmapped `render_state` on a typical room.

The scene is a 6 x 5 m kitchen-living room built with `SceneBuilder`: floor, ceiling, 4 walls,
17 furniture pieces (cabinets, drawers, fridge and microwave as openables, some open), about 45
small objects on the surfaces and inside the open cabinets. States vary the agent's cell, yaw and
horizon, so a batch holds different views. Also reported: compile time, CPU ms per frame (robust
when the machine is shared), ray-box tests per second (brute-force equivalent, and the x-slab
tests the fast path really executes, from its pass counts) and those as fractions of the CPU's
peak FLOP/s (estimated from /proc/cpuinfo, see `cpu_peak_flops`). `--reference` also times the
brute-force renderer for comparison.

    python benchmarks/render.py --json [--resolution 300] [--batch 16] [--reference]
"""

from __future__ import annotations

import argparse
import json
import os
import re
import time

import jax
import jax.numpy as jnp
import numpy as np

from escape_jax.config import SimConfig
from escape_jax.sim import render as R
from escape_jax.sim.builder import SceneBuilder, add_openable
from escape_jax.sim.state import camera, initial_state, primitives

FLOPS_PER_SLAB_TEST = 11  # 2 multiplies, max, min, 2 compares, 2 selects, 2 bit ops, min
FLOPS_PER_BOX_TEST = 25   # a full 3-axis ray-box slab test (6 multiplies, 12 min/max, ...)


def typical_scene(cfg: SimConfig, seed: int = 0):
    """(Scene, SceneInfo, open_ids): a furnished room of ~130 boxes and ~70 objects."""
    sb = SceneBuilder("bench_room", seed=seed, room_type="Kitchen")
    rng = np.random.default_rng(seed)
    W, D, Hh = 6.0, 5.0, 2.7
    sb.nav = {(gx, gz) for gx in range(2, 22) for gz in range(2, 18)}
    sb.add_block("Floor", [0, -0.02, 0], [W, 0, D])
    sb.add_block("Ceiling", [0, Hh, 0], [W, Hh + 0.02, D])
    sb.add_block("Wall", [-0.02, 0, 0], [0, Hh, D])
    sb.add_block("Wall", [W, 0, 0], [W + 0.02, Hh, D])
    sb.add_block("Wall", [0, 0, -0.02], [W, Hh, 0])
    sb.add_block("Wall", [0, 0, D], [W, Hh, D + 0.02])
    opens, surfaces = [], []
    # kitchen run along the +z wall: cabinets under a counter, fridge, microwave
    counter = sb.add_block("CounterTop", [0.9, 0.86, D - 0.65], [4.2, 0.92, D])
    surfaces.append(([0.95, 0.92, D - 0.6], [4.15, 0.92, D - 0.05]))
    for i in range(5):
        x0 = 0.95 + 0.64 * i
        c = add_openable(sb, "Cabinet", [x0, 0.05, D - 0.6], [x0 + 0.6, 0.84, D - 0.02], 4)
        if i % 2 == 0:
            opens.append(c)
            sb.add_block("Bowl", [x0 + 0.15, 0.07, D - 0.4], [x0 + 0.35, 0.15, D - 0.2])
    del counter
    fridge = add_openable(sb, "Fridge", [0.05, 0, D - 0.75], [0.85, 1.9, D - 0.02], 4)
    opens.append(fridge)
    sb.add_block("Apple", [0.3, 0.9, D - 0.5], [0.4, 1.0, D - 0.4])
    sb.add_block("Lettuce", [0.5, 0.9, D - 0.5], [0.7, 1.08, D - 0.3])
    micro = add_openable(sb, "Microwave", [3.4, 0.92, D - 0.55], [3.95, 1.25, D - 0.1], 4)
    opens.append(micro)
    sink = sb.add_object("SinkBasin", [4.3, 0.7, D - 0.65], [5.0, 0.92, D])
    sb.add_box(sink, [4.3, 0, D - 0.65], [5.0, 0.7, D])
    sb.add_block("Faucet", [4.6, 0.92, D - 0.12], [4.7, 1.15, D - 0.02])
    for i in range(3):  # upper cabinets, closed
        x0 = 1.0 + 0.8 * i
        add_openable(sb, "Cabinet", [x0, 1.5, D - 0.35], [x0 + 0.75, 2.2, D - 0.02], 4)
    # drawers at the -x wall, a shelf, a dining table, chairs, sofa, side table, TV
    for i in range(3):
        d = add_openable(sb, "Drawer", [0.02, 0.1 + 0.25 * i, 1.0], [0.5, 0.32 + 0.25 * i, 1.6], 1)
        if i == 1:
            opens.append(d)
    sb.add_block("Dresser", [0.02, 0, 0.95], [0.55, 0.85, 1.65])
    surfaces.append(([0.05, 0.85, 1.0], [0.5, 0.85, 1.6]))
    shelf = sb.add_object("Shelf", [5.6, 0.0, 1.0], [5.98, 1.8, 2.2])
    for y in (0.0, 0.6, 1.2, 1.78):
        sb.add_box(shelf, [5.6, y, 1.0], [5.98, y + 0.03, 2.2])
        surfaces.append(([5.62, y + 0.03, 1.05], [5.96, y + 0.03, 2.15]))
    sb.add_box(shelf, [5.6, 0, 0.98], [5.98, 1.81, 1.0])
    sb.add_box(shelf, [5.6, 0, 2.2], [5.98, 1.81, 2.22])
    table = sb.add_object("DiningTable", [2.2, 0.0, 1.8], [3.6, 0.78, 2.8])
    sb.add_box(table, [2.2, 0.74, 1.8], [3.6, 0.78, 2.8])
    for lx, lz in ((2.25, 1.85), (3.5, 1.85), (2.25, 2.7), (3.5, 2.7)):
        sb.add_box(table, [lx, 0, lz], [lx + 0.05, 0.74, lz + 0.05])
    surfaces.append(([2.25, 0.78, 1.85], [3.55, 0.78, 2.75]))
    for cx, cz in ((2.5, 1.4), (3.2, 1.4), (2.5, 3.0), (3.2, 3.0)):
        ch = sb.add_object("Chair", [cx, 0, cz], [cx + 0.45, 0.95, cz + 0.45])
        sb.add_box(ch, [cx, 0.42, cz], [cx + 0.45, 0.47, cz + 0.45])
        sb.add_box(ch, [cx, 0, cz], [cx + 0.45, 0.42, cz + 0.45], shade=0.7)
        back = cz if cz < 2 else cz + 0.4
        sb.add_box(ch, [cx, 0.47, back], [cx + 0.45, 0.95, back + 0.05])
    sofa = sb.add_object("Sofa", [1.0, 0, 0.05], [3.0, 0.85, 0.95])
    sb.add_box(sofa, [1.0, 0, 0.05], [3.0, 0.45, 0.95])
    sb.add_box(sofa, [1.0, 0.45, 0.05], [3.0, 0.85, 0.3])
    sb.add_box(sofa, [1.0, 0.45, 0.3], [1.15, 0.6, 0.95])
    sb.add_box(sofa, [2.85, 0.45, 0.3], [3.0, 0.6, 0.95])
    surfaces.append(([1.2, 0.45, 0.35], [2.8, 0.45, 0.9]))
    sb.add_block("SideTable", [3.3, 0, 0.1], [3.8, 0.6, 0.6])
    surfaces.append(([3.32, 0.6, 0.12], [3.78, 0.6, 0.58]))
    sb.add_block("TVStand", [4.4, 0, 0.05], [5.6, 0.5, 0.5])
    sb.add_block("Television", [4.6, 0.5, 0.15], [5.4, 1.1, 0.22])
    sb.add_block("HousePlant", [5.5, 0, 4.0], [5.9, 1.2, 4.4])
    sb.add_block("GarbageCan", [5.5, 0, 3.3], [5.85, 0.5, 3.65])
    # small objects scattered on the surfaces
    smalls = ["Mug", "Cup", "Plate", "Book", "Vase", "Apple", "Tomato", "Bread", "Knife", "Fork",
              "Spoon", "CellPhone", "KeyChain", "RemoteControl", "Pen", "Pencil", "Candle",
              "Statue", "WineBottle", "SoapBottle", "Kettle", "Pot", "Pan", "Egg", "Potato"]
    for k in range(42):
        slo, shi = surfaces[k % len(surfaces)]
        sx, sz = rng.uniform(0.04, 0.14, 2)
        sy = rng.uniform(0.03, 0.25)
        x = rng.uniform(slo[0], max(slo[0], shi[0] - sx))
        z = rng.uniform(slo[2], max(slo[2], shi[2] - sz))
        sb.add_block(smalls[k % len(smalls)], [x, slo[1], z], [x + sx, slo[1] + sy, z + sz])
    scene, info = sb.build(cfg)
    return scene, info, opens


def bench_states(cfg: SimConfig, batch: int, seed: int = 0):
    """A stacked batch of `batch` states: open openables, varied cells, yaws and horizons."""
    scene, _, opens = typical_scene(cfg, seed)
    rng = np.random.default_rng(seed)
    base = initial_state(scene, (3.0, 2.5), 0, 30)
    base = base.replace(obj_open=base.obj_open.at[jnp.asarray(opens)].set(True))
    states = []
    for i in range(batch):
        xz = (rng.choice(np.arange(1.0, 5.25, 0.25)), rng.choice(np.arange(1.0, 4.25, 0.25)))
        states.append(base.replace(agent_xz=jnp.asarray(xz, jnp.float32),
                                   yaw=jnp.int32(90 * (i % 4)),
                                   horizon=jnp.int32([0, 15, 30, 45, -15, 60][i % 6])))
    return jax.tree.map(lambda *xs: jnp.stack(xs), *states)


def cpu_peak_flops() -> tuple[float, str]:
    """Peak f32 FLOP/s = cores x clock x SIMD lanes x 2 (FMA) x FMA units (2 on AVX-512 Xeons)."""
    try:
        info = open("/proc/cpuinfo").read()
    except OSError:
        info = ""
    flags = set(re.search(r"flags\s*:\s*(.*)", info).group(1).split()) if "flags" in info else set()
    mhz = [float(m) for m in re.findall(r"cpu MHz\s*:\s*([\d.]+)", info)]
    cores = os.cpu_count() or 1
    clock = (max(mhz) if mhz else 2000.0) * 1e6
    if "avx512f" in flags:
        lanes, units, isa = 16, 2, "avx512"
    elif "avx2" in flags:
        lanes, units, isa = 8, 2, "avx2"
    else:
        lanes, units, isa = 4, 1, "sse"
    fma = 2 if ("fma" in flags or isa == "avx512") else 1
    peak = cores * clock * lanes * fma * units
    how = (f"{cores} cores x {clock / 1e9:.2f} GHz x {lanes} f32 lanes ({isa}) x {fma} (FMA) "
           f"x {units} FMA units")
    return peak, how


def work_per_frame(cfg: SimConfig, states, row_chunk: int, frame_chunk: int) -> dict:
    """Mean per-frame work of the fast path: slab tests executed (each row pass tests
    `row_chunk` slots at every pixel) and boxes meeting the frustum."""
    render = R.make_renderer(cfg, row_chunk=row_chunk, frame_chunk=frame_chunk, with_stats=True)

    def stats(st):
        sc = st.scene
        return render(primitives(st), camera(st, cfg.camera_height), sc.light_dir,
                      sc.light_tint, sc.ambient, sc.obj_type)[1]

    out = jax.jit(jax.vmap(stats))(states)
    pix = cfg.resolution ** 2
    return dict(slab_tests=float(jnp.mean(out["row_passes"])) * row_chunk * pix,
                frustum_boxes=float(jnp.mean(out["frustum_boxes"])))


def _time(fn, args, reps: int) -> tuple[float, float, float]:
    """(compile s, wall s per call, this process's CPU s per call: robust on a shared machine)."""
    t0 = time.perf_counter()
    jax.block_until_ready(fn(*args))
    compile_s = time.perf_counter() - t0
    t0, c0 = time.perf_counter(), time.process_time()
    for _ in range(reps):
        out = fn(*args)
    jax.block_until_ready(out)
    return compile_s, (time.perf_counter() - t0) / reps, (time.process_time() - c0) / reps


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--resolution", type=int, default=300)
    ap.add_argument("--batch", type=int, default=16)
    ap.add_argument("--reps", type=int, default=5)
    ap.add_argument("--row-chunk", type=int, default=R.DEFAULT_ROW_CHUNK)
    ap.add_argument("--frame-chunk", type=int, default=R.DEFAULT_FRAME_CHUNK)
    ap.add_argument("--reference", action="store_true", help="also time render_reference")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    cfg = SimConfig(resolution=args.resolution)
    rows = []

    def emit(name, value, unit, **kw):
        rows.append(dict(name=name, resolution=args.resolution, **kw, value=value, unit=unit))

    states = bench_states(cfg, max(args.batch, 1))
    shown = float(jnp.mean(jnp.sum(jax.vmap(lambda s: primitives(s).shown)(states), -1)))
    render = R.make_renderer(cfg, row_chunk=args.row_chunk, frame_chunk=args.frame_chunk)

    def one(st):
        sc = st.scene
        return render(primitives(st), camera(st, cfg.camera_height), sc.light_dir,
                      sc.light_tint, sc.ambient, sc.obj_type)

    fps = {}
    for b in sorted({1, args.batch}):
        sub = jax.tree.map(lambda x: x[:b], states)
        fn = jax.jit(jax.vmap(one))
        comp, per, cpu = _time(fn, (sub,), args.reps)
        fps[b] = b / per
        emit("render_fps", fps[b], "frames/s", batch=b)
        emit("render_compile_s", comp, "s", batch=b)
        emit("render_cpu_ms_per_frame", 1000 * cpu / b, "ms", batch=b,
             note="CPU time of this process (all threads); frames/s on idle cores ~ cores/this")
    if args.reference:
        def ref(st):
            sc = st.scene
            return R.render_reference(primitives(st), camera(st, cfg.camera_height), sc.light_dir,
                                      sc.light_tint, sc.ambient, sc.obj_type, cfg)
        b = args.batch
        sub = jax.tree.map(lambda x: x[:b], states)
        comp, per, _ = _time(jax.jit(jax.vmap(ref)), (sub,), max(1, args.reps // 2))
        emit("render_reference_fps", b / per, "frames/s", batch=b)
        pix = args.resolution ** 2
        emit("render_reference_box_tests_per_s", b / per * pix * cfg.max_boxes, "tests/s", batch=b)
    work = work_per_frame(cfg, states, args.row_chunk, args.frame_chunk)
    peak, how = cpu_peak_flops()
    f = fps[args.batch]
    pix = args.resolution ** 2
    # what a brute-force caster would need for the same frames (every shown box at every pixel)
    emit("render_box_tests_per_s", f * pix * shown, "tests/s", batch=args.batch,
         meaning="brute-force-equivalent ray-box tests (pixels x shown boxes x fps)",
         shown_boxes=shown, frustum_boxes=work["frustum_boxes"])
    emit("render_slab_tests_per_s", f * work["slab_tests"], "tests/s", batch=args.batch,
         meaning="x-slab tests the fast path executes", tests_per_frame=round(work["slab_tests"]))
    emit("render_fraction_of_peak", f * work["slab_tests"] * FLOPS_PER_SLAB_TEST / peak,
         "fraction", batch=args.batch, flops_per_test=FLOPS_PER_SLAB_TEST, peak_flops=peak,
         peak_estimate=how, note="executed slab tests only; shading and setup not counted")
    emit("render_equivalent_fraction_of_peak", f * pix * shown * FLOPS_PER_BOX_TEST / peak,
         "fraction", batch=args.batch, flops_per_test=FLOPS_PER_BOX_TEST, peak_flops=peak)
    # the headline line last, exactly as the README quotes it
    head = [r for r in rows if r["name"] == "render_fps" and r["batch"] == args.batch][0]
    rows.remove(head)
    rows.append({"name": "render_fps", "resolution": args.resolution, "batch": args.batch,
                 "value": round(head["value"], 2), "unit": "frames/s"})
    for r in rows:
        if args.json:
            print(json.dumps(r))
        else:
            extra = {k: v for k, v in r.items() if k not in ("name", "value", "unit")}
            print(f"{r['name']:36s} {r['value']:.4g} {r['unit']}  {extra}")


if __name__ == "__main__":
    main()

"""Does the memory learn its map from the frames? Overfit one fixed window, real vs black frames.

Issue 22's diagnosis as a reusable experiment: the project's own `train()` fits one fixed
window of `--frames` frames (one trajectory of `--data`, cut with `Record.head`) on the tiny
preset, once with its real frames and once with black ones, each with the grid's origin fixed
at the start or moved by random whole cells at every step (`shift_cells`, label re-lifted, so
only frames and poses can say where things lie). The fitted model is scored on the same window
(`evaluate_perception`), under the same control it trained with; shifted runs are scored on
`--eval-shifts` random shifts. A model that reads the frames scores clearly higher with real
frames than with black ones; one that memorises the window per cell scores about the same.

One JSON line per (variant, frames, shift): map mIoU, Floor IoU, final losses, seconds.

    python experiments/memory_learnability.py --data runs/data/tiny_train --variants baseline
    python experiments/memory_learnability.py --data runs/data/tiny_train \\
        --variants baseline,turns,shared,geometry,depth,lss,all --shift on
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import tempfile
import time
from pathlib import Path

from escape_jax.eval.perception import evaluate_perception
from escape_jax.model.config import MappingConfig
from escape_jax.records import TrajectoryDataset, write_records
from escape_jax.train.config import PerceptionTrainConfig
from escape_jax.train.perception import train

# variant -> (MappingConfig overrides, PerceptionTrainConfig overrides used with shifts)
VARIANTS = {
    "baseline": ({}, {}),
    "turns": ({}, {"rotate": True}),
    "shared": ({"shared_query": True}, {}),
    "geometry": ({"ome_geometry": True}, {}),
    "depth": ({"depth_bins": 16}, {}),
    "lss": ({"depth_bins": 16, "depth_weighting": True}, {}),
    "geometry_depth": ({"ome_geometry": True, "depth_bins": 16}, {}),
    "geometry_lss": ({"ome_geometry": True, "depth_bins": 16, "depth_weighting": True}, {}),
    "evidence": ({"ome_geometry": True, "depth_bins": 16, "depth_evidence": True}, {}),
    "evidence_lss": ({"ome_geometry": True, "depth_bins": 16, "depth_evidence": True,
                      "depth_weighting": True}, {}),
    "lift": ({"depth_bins": 16, "class_embed": True, "lift": True}, {}),
    "lift_all": ({"shared_query": True, "ome_geometry": True, "depth_bins": 16,
                  "class_embed": True, "lift": True}, {"rotate": True}),
    "all": ({"shared_query": True, "ome_geometry": True, "depth_bins": 16,
             "depth_weighting": True, "depth_evidence": True}, {"rotate": True}),
}


def fixed_window(data: str, trajectory: int, frames: int, copies: int, out: Path) -> Path:
    """A dataset of `copies` copies of the first `frames` frames of one trajectory: every
    training window is that window; evaluation draws one shift per copy."""
    rec = TrajectoryDataset(data)[trajectory].head(frames)
    return write_records(out, [rec] * copies)


def run_one(window: Path, workdir: Path, variant: str, black: bool, shift: int, args) -> dict:
    """Train one model on the window and score it under its own control."""
    mkw, tkw = VARIANTS[variant]
    mcfg = MappingConfig.tiny(**mkw)
    tcfg = PerceptionTrainConfig.tiny(
        window=args.frames, batch=args.batch, steps=args.steps, lr=args.lr, warmup=args.warmup,
        checkpoint_every=args.steps, log_every=max(1, args.steps // 10), seed=args.seed,
        shift_cells=shift, control="black" if black else "",
        **(tkw if shift else {}))
    t0 = time.perf_counter()
    state = train(tcfg, window, workdir, mcfg=mcfg, quiet=True)
    seconds = time.perf_counter() - t0
    control = "+".join(["black"] * black + ["shift"] * bool(shift)) or "none"
    res = evaluate_perception(state.params, dataclasses.replace(mcfg, dense_sampling=False),
                              str(window), frames=args.frames,
                              limit=args.eval_shifts if shift else 1, quiet=True,
                              control=control, shift_cells=shift, seed=args.seed + 1)
    last = json.loads((workdir / "metrics.jsonl").read_text().splitlines()[-1])
    return {"variant": variant, "frames": "black" if black else "real", "shift_cells": shift,
            "steps": args.steps, "map_miou": round(res["map_miou"], 4),
            "floor_iou": round(res["floor_iou"], 4), "eval_windows": res["n"],
            "l_map": round(last["l_map"], 4),
            **({"l_depth": round(last["l_depth"], 4)} if "l_depth" in last else {}),
            "train_s": round(seconds, 1), "mapping": mkw, "train": tkw if shift else {}}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", required=True, help="a tiny-preset dataset (escape alfred collect "
                                                  "--preset tiny)")
    ap.add_argument("--trajectory", type=int, default=0)
    ap.add_argument("--frames", type=int, default=12)
    ap.add_argument("--steps", type=int, default=600)
    ap.add_argument("--batch", type=int, default=2)
    ap.add_argument("--lr", type=float, default=1e-3)
    ap.add_argument("--warmup", type=int, default=20)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--variants", default="baseline", help=f"comma list of {sorted(VARIANTS)}")
    ap.add_argument("--shift", choices=("off", "on", "both"), default="both")
    ap.add_argument("--shift-cells", type=int, default=4)
    ap.add_argument("--eval-shifts", type=int, default=8, help="shifted windows scored")
    ap.add_argument("--black", choices=("off", "on", "both"), default="both",
                    help="black frames: off = real only, on = black only")
    args = ap.parse_args(argv)
    variants = args.variants.split(",")
    unknown = [v for v in variants if v not in VARIANTS]
    if unknown:
        ap.error(f"unknown variants {unknown}; known: {sorted(VARIANTS)}")
    shifts = {"off": [0], "on": [args.shift_cells], "both": [0, args.shift_cells]}[args.shift]
    blacks = {"off": [False], "on": [True], "both": [False, True]}[args.black]
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        window = fixed_window(args.data, args.trajectory, args.frames, args.eval_shifts,
                              root / "window")
        for variant in variants:
            for shift in shifts:
                for black in blacks:
                    work = root / f"{variant}-{shift}-{int(black)}"
                    print(json.dumps(run_one(window, work, variant, black, shift, args)),
                          flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

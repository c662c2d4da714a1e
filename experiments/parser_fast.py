"""How few epochs a goal+steps parser needs, with and without a moving average of its params.

Trains one parser (`train.train`, `--ema` decay for `TrainConfig.ema_decay`), saves the raw
and the averaged params after each epoch to `<out>/<name>/epoch_<k>_{raw,ema}` and scores
each snapshot on dev_unseen (selection) and valid_seen (report), goal+steps and goal only.
`--ensemble DIR ...` instead scores saved parsers together (their log-probabilities
averaged, as `bundle.Ensemble` does).

    python experiments/parser_fast.py --out runs/fast --name m1 --epochs 6 --seed 1 --ema 0.999
    python experiments/parser_fast.py --ensemble runs/fast/m1/epoch_6_raw runs/fast/m2/epoch_6_raw

Prints JSON lines.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from pathlib import Path

from escape_jax.language import bundle as B
from escape_jax.language.evaluate import evaluate
from escape_jax.language.train import TrainConfig, shipped_recipe, train

SPLITS = ("dev_unseen", "valid_seen")


def score(parser, tag: dict, goal_only=(False, True)) -> None:
    for split in SPLITS:
        for g in goal_only:
            t = time.time()
            r = evaluate(split, goal_only=g, bundle=parser)
            print(json.dumps({**tag, "split": split, "mode": r["mode"],
                              "exact_match": r["exact_match"],
                              "exact_match_no_toggle": r["exact_match_no_toggle"],
                              "eval_seconds": round(time.time() - t, 1)}), flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="runs/fast")
    ap.add_argument("--name", default="run")
    ap.add_argument("--epochs", type=int, default=6)
    ap.add_argument("--stop-after", type=int)
    ap.add_argument("--lr", type=float, default=3e-3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--ema", type=float, default=0.0)
    ap.add_argument("--modes", nargs="+", default=["goal", "goal+steps"])
    ap.add_argument("--dropout", type=float, default=0.1)
    ap.add_argument("--limit", type=int, help="at most this many train trajectories (a smoke run)")
    ap.add_argument("--score-from", type=int, default=1, help="score epochs from this one on")
    ap.add_argument("--ensemble", nargs="+", help="score these saved parsers as one ensemble")
    args = ap.parse_args()
    if args.ensemble:
        score(B.Ensemble(tuple(B.load(d) for d in args.ensemble)), {"ensemble": args.ensemble})
        return
    cfg = TrainConfig(epochs=args.epochs, stop_after=args.stop_after, learning_rate=args.lr,
                      seed=args.seed, ema_decay=args.ema, modes=tuple(args.modes),
                      limit=args.limit)
    model = dataclasses.replace(shipped_recipe()["."][0][1], dropout=args.dropout)
    out = Path(args.out) / args.name
    t0 = time.time()
    clock = {"train": 0.0, "last": time.time()}

    def on_epoch(epoch, bundles):
        clock["train"] += time.time() - clock["last"]
        for kind, b in bundles.items():
            b.save(out / f"epoch_{epoch}_{kind}")
            if epoch >= args.score_from:
                score(b, {"name": args.name, "epoch": epoch, "params": kind,
                          "train_seconds": round(clock["train"], 1)})
        clock["last"] = time.time()

    train(cfg, model, on_epoch=on_epoch)
    print(json.dumps({"name": args.name, "total_seconds": round(time.time() - t0, 1),
                      "train_seconds": round(clock["train"], 1)}), flush=True)


if __name__ == "__main__":
    main()

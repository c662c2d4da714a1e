"""Choose the goal memory's weight and floor on a held-out split of seen-scene trajectories.

valid_seen's trajectories are new tasks in train scenes, so the split that can choose how much
to trust remembered training goals is made of train trajectories the parser has not seen:
250 of them drawn with `--seed`, the rest train a goal-only specialist with the shipped recipe
(`shipped_recipe()["goal"]`, ~20-40 minutes on 2 cores), and every (weight, floor) of the grid
is scored on the 250 (all-fields exact match, goal only) with the memory of the rest.

    python experiments/parser_memory.py --out runs/dev_seen            # JSON lines
    python experiments/parser_memory.py --out runs/dev_seen --model runs/dev_seen/goal  # reuse

dev_unseen (other floor plans) is scored too, as the check that unseen scenes do not pay.
"""

from __future__ import annotations

import argparse
import gzip
import json
from pathlib import Path

import numpy as np

from escape_jax.alfred.data import episodes, load_trajectories
from escape_jax.language import bundle as B
from escape_jax.language import memory
from escape_jax.language.labels import FIELDS, field_values
from escape_jax.language.train import shipped_recipe, train

GRID_WEIGHT = (0.0, 0.1, 0.3, 1.0, 3.0)  # the first best (weight, floor) in grid order is shipped
GRID_FLOOR = (0.01, 0.1)


def split_train(out: Path, seed: int, held: int) -> tuple[Path, Path]:
    trajs = load_trajectories("train")
    pick = set(np.random.default_rng(seed).choice(len(trajs), held, replace=False).tolist())
    paths = out / "train_minus.jsonl.gz", out / "dev_seen.jsonl.gz"
    for path, keep in zip(paths, (lambda i: i not in pick, lambda i: i in pick)):
        with gzip.open(path, "wt") as f:
            for i, t in enumerate(trajs):
                if keep(i):
                    f.write(json.dumps(t) + "\n")
    return paths


def exact(model, mem, eps) -> float:
    preds, _ = B.Ensemble((model,), mem).predict([e.goal for e in eps], [None] * len(eps))
    truth = [field_values(e.task_type, e.pddl_params) for e in eps]
    return float(np.mean([all(p[f] == t[f] for f in FIELDS) for p, t in zip(preds, truth)]))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="runs/dev_seen")
    ap.add_argument("--model", help="a specialist already trained on <out>/train_minus")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--held", type=int, default=250)
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    train_path, dev_path = split_train(out, args.seed, args.held)
    if args.model:
        model = B.load(args.model)
    else:
        cfg, model_cfg = shipped_recipe()["goal"][0]
        model = train(cfg, model_cfg, data=train_path, out_dir=out / "goal")
    rest = episodes(load_trajectories("train", train_path))
    splits = {"dev_seen": episodes(load_trajectories("train", dev_path)),
              "dev_unseen": episodes(load_trajectories("dev_unseen"))}
    for w in GRID_WEIGHT:
        for fl in GRID_FLOOR:
            mem = memory.from_episodes(rest, model.tokenizer, model.space, model.max_len,
                                       weight=w, floor=fl) if w else None
            for name, eps in splits.items():
                print(json.dumps({"name": "parser_exact_match", "split": name, "mode": "goal",
                                  "memory_weight": w, "memory_floor": fl,
                                  "value": exact(model, mem, eps), "episodes": len(eps)}),
                      flush=True)
            if not w:
                break


if __name__ == "__main__":
    main()

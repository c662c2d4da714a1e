"""Parser training cost: the jitted steps per length bucket, and one epoch of recipe entries.

`--steps` times the fine-tuning step and the masked-word step of the shipped recipe's models
(real vocabulary and label space, batch 64, random words) at each length bucket a training row
can be cut to; `--epoch NAME ...` runs the first epoch of the named `shipped_recipe()`
entries (compiling included) through `train.train`. JSON lines, one per figure.

    python benchmarks/parser_training.py --steps
    python benchmarks/parser_training.py --steps --model dropout=0   # a variant's steps
    python benchmarks/parser_training.py --epoch member_1 member_2
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib
import json
import time

import jax
import numpy as np

from escape_jax.language.parser import Parser, ParserConfig
from escape_jax.language.pretrain import mask_tokens, targets_at

T = importlib.import_module("escape_jax.language.train")  # the package exports train()


def _ms_per_step(step, params, opt_state, batch, repeats: int) -> float:
    """Each step takes the last one's params and optimiser state, as in training (independent
    calls could overlap on the cores and read faster than training runs)."""
    key = jax.random.PRNGKey(1)
    params, opt_state, *_ = jax.block_until_ready(step(params, opt_state, *batch, key))  # compile
    t = time.perf_counter()
    for _ in range(repeats):
        params, opt_state, *out = step(params, opt_state, *batch, key)
    jax.block_until_ready(out)
    return (time.perf_counter() - t) / repeats * 1e3


def steps(repeats: int, overrides: dict) -> None:
    (cfg, fine_model), (goal_cfg, goal_model) = (T.shipped_recipe()[k][0] for k in (".", "goal"))
    fine_model = dataclasses.replace(fine_model, **overrides)
    goal_model = dataclasses.replace(goal_model, **overrides)
    _, _, fine_model = T._vocabulary(cfg, fine_model, None)
    goal_model = dataclasses.replace(goal_model, vocab_size=fine_model.vocab_size,
                                     field_sizes=fine_model.field_sizes)
    rng, b = np.random.default_rng(0), cfg.batch_size
    for kind, model_cfg, lengths in (("finetune", fine_model, (8, 16, 24, 32, 64, 96, 128, 160, 192)),
                                     ("masked_word", goal_model, (8, 16, 24, 32))):
        params = Parser(model_cfg).init(jax.random.PRNGKey(0), np.zeros((1, 32), np.int32),
                                        mlm_positions=np.zeros(1, np.int32) if kind != "finetune"
                                        else None)["params"]
        for length in lengths:
            ids = rng.integers(5, model_cfg.vocab_size, (b, length)).astype(np.int32)
            ids[:, 0] = 2
            if kind == "finetune":
                init, step = T._train_step(model_cfg, cfg, 10_000)
                batch = (ids, np.zeros((b, len(model_cfg.field_sizes)), np.int32),
                         np.ones(b, np.float32))
            else:
                init, step = T._pretrain_step(model_cfg, goal_cfg, 10_000)
                inputs, targets, w = mask_tokens(ids, goal_cfg.mask_rate, model_cfg.vocab_size, rng)
                batch = (inputs, *targets_at(targets, w, goal_cfg.mask_rate))
            ms = _ms_per_step(step, params, init(params), batch, repeats)
            print(json.dumps({"name": f"parser_{kind}_step", "tokens": length, "batch": b,
                              "model": overrides, "value": round(ms, 1), "unit": "ms"}),
                  flush=True)


def epochs(names) -> None:
    recipe = T.shipped_recipe()
    for name in names:
        cfg, model_cfg = recipe[name][0]
        t = time.time()
        bundle = T.train(dataclasses.replace(cfg, stop_after=1), model_cfg, log=None)
        print(json.dumps({"name": "parser_first_epoch", "entry": name,
                          "examples": bundle.info["examples"],
                          "pretrain_epochs": cfg.pretrain_epochs,
                          "value": round(time.time() - t, 1), "unit": "s"}), flush=True)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", action="store_true")
    ap.add_argument("--epoch", nargs="+", default=[], choices=sorted(T.shipped_recipe()))
    ap.add_argument("--repeats", type=int, default=20)
    ap.add_argument("--model", nargs="+", default=[], metavar="FIELD=VALUE",
                    help="--steps with these ParserConfig fields changed")
    args = ap.parse_args(argv)
    defaults = {k: v for k, v in dataclasses.asdict(ParserConfig()).items()
                if isinstance(v, (int, float)) and k != "vocab_size"}
    overrides = {}
    for item in args.model:
        field, _, value = item.partition("=")
        try:
            overrides[field] = type(defaults[field])(value)
        except (KeyError, ValueError):
            ap.error(f"--model {item!r}: want FIELD=VALUE, FIELD one of {sorted(defaults)} "
                     f"and VALUE a number of its type")
    if not args.steps and not args.epoch:
        ap.error("nothing to measure: give --steps and/or --epoch NAME ...")
    if args.steps:
        steps(args.repeats, overrides)
    epochs(args.epoch)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

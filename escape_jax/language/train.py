"""Training the instruction parser from scratch on ALFRED's train annotations (CPU, minutes).

Every (trajectory, annotation) episode gives two examples, the goal alone and the goal with its
step-by-step instructions, so one model serves both input modes. Examples are cut to their
length bucket (`bucket_length`: multiples of 8 up to 32 tokens, of 32 beyond; padding is
masked, so this changes the cost, not the model: a goal is 10.3 tokens on average) and
batched within a bucket; a batch is padded with zero-weight rows to a fixed size, so there is
one compiled step per bucket. Losses stay on the device until the epoch ends (no host round
trip per step). The same seed gives the same batches, the same dropout and the same params.
`pretrain_epochs` first pretrains the encoder on the split's own sentences (pretrain.py; the
goal specialists of the shipped recipe use it: docs/language.md).
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import time
from pathlib import Path
from typing import Callable, Sequence

import jax
import jax.numpy as jnp
import numpy as np
import optax

from escape_jax.alfred.data import episodes, load_trajectories
from escape_jax.errors import UserError
from escape_jax.language import memory
from escape_jax.language.bundle import META_FILE, ParserBundle, folder_for, load
from escape_jax.language.labels import FIELDS, build_label_space, field_values
from escape_jax.language.parser import Parser, ParserConfig
from escape_jax.language.pretrain import mlm_loss_fn, pretrain, sentence_examples, with_encoder
from escape_jax.language.tokenizer import build_tokenizer

MODES = ("goal", "goal+steps")


@dataclasses.dataclass(frozen=True)
class TrainConfig:
    epochs: int = 8
    batch_size: int = 64
    learning_rate: float = 2e-3
    warmup_steps: int = 200
    weight_decay: float = 0.01
    label_smoothing: float = 0.05
    min_count: int = 2
    seed: int = 0
    limit: int | None = None  # at most this many train trajectories (tests)
    modes: tuple[str, ...] = MODES
    stop_after: int | None = None  # stop after this many epochs of the `epochs`-long schedule
    pretrain_epochs: int = 0       # masked-word pretraining of the encoder first (pretrain.py)
    mask_rate: float = 0.15
    pretrain_seed: int | None = None  # the pretraining's seed (None: `seed`)
    ema_decay: float = 0.0  # > 0: the saved params are this exponential moving average

    @property
    def pretraining_seed(self) -> int:
        return self.seed if self.pretrain_seed is None else self.pretrain_seed

    @classmethod
    def tiny(cls, **kw) -> "TrainConfig":
        return dataclasses.replace(cls(epochs=1, batch_size=16, warmup_steps=2, limit=24), **kw)

    @classmethod
    def default(cls, **kw) -> "TrainConfig":
        return dataclasses.replace(cls(), **kw)

    def __post_init__(self):
        bad = set(self.modes) - set(MODES)
        if bad or not self.modes:
            raise ValueError(f"modes must be a non-empty subset of {MODES}, got {self.modes}")
        if self.epochs < 1 or self.batch_size < 1:
            raise ValueError("epochs and batch_size must be >= 1")
        if self.pretrain_epochs < 0 or not 0.0 < self.mask_rate < 1.0:
            raise ValueError("pretrain_epochs must be >= 0 and mask_rate in (0, 1)")
        if not 0.0 <= self.ema_decay < 1.0:
            raise ValueError(f"ema_decay must be in [0, 1), got {self.ema_decay}")


def bucket_length(n: int) -> int:
    """The padded length a training row of n tokens is cut to: fine buckets for the many short
    goals and sentences, coarse ones for goal+steps texts (each bucket compiles a step, ~10 s;
    finer ones there would save less compute than they cost to compile)."""
    return -(-n // 8) * 8 if n <= 32 else -(-n // 32) * 32


def trim(ids: np.ndarray) -> np.ndarray:
    """`ids` (padded by the tokenizer to a multiple of 32) cut to its bucket_length."""
    return ids[:bucket_length(max(int(np.count_nonzero(ids)), 1))]


def make_examples(eps, tokenizer, space, max_len: int, modes=MODES):
    """(ids (bucket length,), label indices (n_fields,)) per episode and mode."""
    xs, ys = [], []
    for e in eps:
        lab = space.encode(field_values(e.task_type, e.pddl_params))
        y = np.array([lab[f] for f in FIELDS], np.int32)
        for m in modes:
            xs.append(trim(tokenizer.encode_episode(
                e.goal, e.steps if m == "goal+steps" else None, max_len)))
            ys.append(y)
    return xs, ys


def _batches(xs, ys, batch_size: int, rng: np.random.Generator):
    """Shuffled fixed-size batches within length buckets; rows past the data have weight 0."""
    buckets: dict[int, list[int]] = {}
    for i, x in enumerate(xs):
        buckets.setdefault(len(x), []).append(i)
    plan = []
    for length in sorted(buckets):
        idx = np.array(buckets[length])
        rng.shuffle(idx)
        plan += [(length, idx[k:k + batch_size]) for k in range(0, len(idx), batch_size)]
    order = rng.permutation(len(plan))
    for o in order:
        length, idx = plan[o]
        ids = np.zeros((batch_size, length), np.int32)
        ids[:, 0] = 2  # padded rows hold a lone <goal> so that no row is all padding
        y = np.zeros((batch_size, len(FIELDS)), np.int32)
        w = np.zeros(batch_size, np.float32)
        for j, i in enumerate(idx):
            ids[j], y[j], w[j] = xs[i], ys[i], 1.0
        yield ids, y, w


def make_schedule(cfg: TrainConfig, total_steps: int):
    """The learning rate after n updates: linear warm-up, cosine to 2% of the peak."""
    return optax.warmup_cosine_decay_schedule(
        0.0, cfg.learning_rate, min(cfg.warmup_steps, max(total_steps // 2, 1)),
        max(total_steps, 2), cfg.learning_rate * 0.02)


def make_tx(cfg: TrainConfig) -> optax.GradientTransformation:
    """AdamW (no decay on biases, norms and embeddings) and global-norm clipping at 1, without
    the learning rate: the step takes it as an argument (`_update_step`), so that runs of
    different lengths share one compiled step."""
    return optax.chain(optax.clip_by_global_norm(1.0),
                       optax.adamw(None, weight_decay=cfg.weight_decay, mask=decay_mask))


def decay_mask(params):
    """True for the params weight decay applies to: kernels, not biases, norms or embeddings."""
    return jax.tree_util.tree_map_with_path(
        lambda path, x: x.ndim > 1 and "Embed" not in jax.tree_util.keystr(path), params)


def _loss_fn(model, smoothing, sizes):
    def loss(params, ids, y, w, key):
        logits = model.apply({"params": params}, ids, train=True, rngs={"dropout": key})
        total, accs = 0.0, []
        for k, (f, n) in enumerate(sizes):
            target = optax.smooth_labels(jax.nn.one_hot(y[:, k], n), smoothing)
            ce = optax.softmax_cross_entropy(logits[f], target)
            total = total + jnp.sum(ce * w) / jnp.maximum(jnp.sum(w), 1.0)
            accs.append(jnp.argmax(logits[f], -1) == y[:, k])
        exact = jnp.all(jnp.stack(accs, -1), -1)
        return total, jnp.sum(exact * w) / jnp.maximum(jnp.sum(w), 1.0)
    return loss


def _optimiser_config(cfg: TrainConfig) -> TrainConfig:
    """`cfg` with the fields the optimiser and loss do not read reset, so that runs differing
    only in seed share one compiled step (`_train_step`)."""
    return TrainConfig(learning_rate=cfg.learning_rate, warmup_steps=cfg.warmup_steps,
                       weight_decay=cfg.weight_decay, label_smoothing=cfg.label_smoothing)


def _update_step(loss, tx: optax.GradientTransformation, has_aux: bool):
    """The jitted step (params, opt_state, learning rate, *batch) -> (params, opt_state,
    loss[, aux...]) of one optimiser update on `loss(params, *batch)`; the updates are scaled
    by the rate as optax's own `scale_by_learning_rate` does, to the bit."""
    @jax.jit
    def step(params, opt_state, lr, *batch):
        out, g = jax.value_and_grad(loss, has_aux=has_aux)(params, *batch)
        upd, opt_state = tx.update(g, opt_state, params)
        upd = jax.tree_util.tree_map(lambda u: jnp.array(-1 * lr, dtype=u.dtype) * u, upd)
        return (optax.apply_updates(params, upd), opt_state, *(out if has_aux else (out,)))
    return step


def _scheduled(tx: optax.GradientTransformation, step, cfg: TrainConfig, total_steps: int):
    """(init, step) over the state (updates done, optimiser state): each update at the
    schedule's rate for its count, computed by a jitted call of its own (the same values as
    the schedule inside the step gave before: the recipe's params are unchanged, tested)."""
    schedule = jax.jit(make_schedule(cfg, total_steps))

    def init(params):
        return 0, jax.jit(tx.init)(params)

    def run(params, state, *batch):
        count, opt_state = state
        params, opt_state, *out = step(params, opt_state, schedule(np.int32(count)), *batch)
        return (params, (count + 1, opt_state), *out)
    return init, run


@jax.jit
def _ema_update(ema, params, decay, t):
    """The moving average after update t (0-based); its decay ramps up as (1 + t) / (10 + t)
    so that the random initial params fade within the first steps."""
    d = jnp.minimum(decay, (1.0 + t) / (10.0 + t))
    return jax.tree_util.tree_map(lambda e, p: e + (1.0 - d) * (p - e), ema, params)


@functools.lru_cache(maxsize=8)
def _shared_train_step(model_cfg: ParserConfig, cfg: TrainConfig):
    """(optimiser, jitted step) for these configs, whatever the run's length."""
    tx = make_tx(cfg)
    loss = _loss_fn(Parser(model_cfg), cfg.label_smoothing, model_cfg.field_sizes)
    return tx, _update_step(loss, tx, has_aux=True)


@functools.lru_cache(maxsize=8)
def _shared_pretrain_step(model_cfg: ParserConfig, cfg: TrainConfig):
    """(optimiser, jitted masked-word step), as `_shared_train_step`."""
    tx = make_tx(cfg)
    return tx, _update_step(mlm_loss_fn(Parser(model_cfg)), tx, has_aux=False)


def _train_step(model_cfg: ParserConfig, cfg: TrainConfig, total_steps: int):
    """(init, step) of a run of `total_steps` updates (`_scheduled`). The jitted step is
    memoised per config and does not depend on the length, so the recipe's runs of one model
    config (`.`, member_1 and member_2; the six goal specialists) compile each length bucket
    once, not once per run (~70 s for the nine buckets of `.` on 2 cores)."""
    cfg = _optimiser_config(cfg)
    return _scheduled(*_shared_train_step(model_cfg, cfg), cfg, total_steps)


def _pretrain_step(model_cfg: ParserConfig, cfg: TrainConfig, total_steps: int):
    """(init, masked-word step), shared as `_train_step`'s is (the 3- and 6-epoch pretrainings
    of the recipe share its compilations)."""
    cfg = _optimiser_config(cfg)
    return _scheduled(*_shared_pretrain_step(model_cfg, cfg), cfg, total_steps)


def train(cfg: TrainConfig | None = None, model_cfg: ParserConfig | None = None,
          data: str | Path | None = None, out_dir: str | Path | None = None,
          log: Callable[[str], None] | None = print,
          init: ParserBundle | None = None, encoder=None,
          on_epoch: Callable[[int, dict[str, ParserBundle]], None] | None = None) -> ParserBundle:
    """Train a parser on `load_trajectories('train', data)`; save it to out_dir if given.

    With `init`, training continues from that parser's params (its tokenizer, labels and
    config are kept; model_cfg is ignored) with a fresh optimiser and schedule. With
    `cfg.pretrain_epochs`, the encoder is first pretrained on the split's sentences
    (pretrain.py) with the same batch size, learning rate and weight decay. `encoder`, the
    params `pretrain_encoder` returned for the same data and configs, stands for that
    pretraining (one pretraining shared by several fine-tuning runs): it is not run again."""
    cfg = cfg or TrainConfig.default()
    model_cfg = model_cfg or ParserConfig.default()
    t0 = time.time()
    eps, texts = _corpus(cfg, data)[:2]
    if init is not None:
        tokenizer, space, model_cfg = init.tokenizer, init.space, init.config
    else:
        tokenizer, space, model_cfg = _vocabulary(cfg, model_cfg, data)
    xs, ys = make_examples(eps, tokenizer, space, model_cfg.max_len, cfg.modes)
    model = Parser(model_cfg)
    key = jax.random.PRNGKey(cfg.seed)
    key, init_key = jax.random.split(key)
    params = jax.jit(model.init)(init_key, jnp.zeros((1, 32), jnp.int32))["params"]
    if init is not None:
        params = jax.tree_util.tree_map(jnp.asarray, init.params)
    pretrain_history, shared_encoder = [], encoder is not None
    if (cfg.pretrain_epochs or encoder is not None) and init is not None:
        raise ValueError("pretraining applies to a fresh parser, not to one given as init")
    if cfg.pretrain_epochs and encoder is None:
        encoder, pretrain_history = _pretrain(cfg, model_cfg, texts, tokenizer, log)
    if encoder is not None:
        params = with_encoder(params, encoder)
    steps_per_epoch = sum(-(-n // cfg.batch_size) for n in
                          np.unique([len(x) for x in xs], return_counts=True)[1])
    init_opt, step = _train_step(model_cfg, cfg, steps_per_epoch * cfg.epochs)
    opt_state = init_opt(params)

    rng = np.random.default_rng(cfg.seed)
    history, ema, t = [], (params if cfg.ema_decay else None), 0
    saved = lambda: params if ema is None else ema
    for epoch in range(cfg.stop_after or cfg.epochs):
        te, ls, accs, ns = time.time(), [], [], []
        for ids, y, w in _batches(xs, ys, cfg.batch_size, rng):
            key, sub = jax.random.split(key)
            params, opt_state, l, acc = step(params, opt_state, ids, y, w, sub)
            if ema is not None:
                ema = _ema_update(ema, params, cfg.ema_decay, t)
            t += 1
            ls.append(l), accs.append(acc), ns.append(float(w.sum()))
        ns, ls, accs = np.array(ns), np.asarray(jnp.stack(ls)), np.asarray(jnp.stack(accs))
        rec = {"epoch": epoch + 1, "loss": float(np.dot(ls, ns) / ns.sum()),
               "train_exact": float(np.dot(accs, ns) / ns.sum()), "seconds": time.time() - te}
        history.append(rec)
        if out_dir is not None:  # every epoch, so that an interrupted run leaves a usable parser
            ParserBundle(tokenizer, space, model_cfg, saved()).save(out_dir, {"history": history})
        if on_epoch is not None:
            snap = {"raw": params} if ema is None else {"raw": params, "ema": ema}
            on_epoch(epoch + 1, {k: ParserBundle(tokenizer, space, model_cfg, v)
                                 for k, v in snap.items()})
        if log:
            log(f"epoch {rec['epoch']}/{cfg.epochs} loss {rec['loss']:.4f} "
                f"train exact (argmax, dropout on) {rec['train_exact']:.4f} "
                f"{rec['seconds']:.0f}s")
    info = {"train_config": {k: v for k, v in dataclasses.asdict(cfg).items()},
            "episodes": len(eps), "examples": len(xs), "history": history,
            "pretrain_history": pretrain_history, "shared_encoder": shared_encoder,
            "train_seconds": time.time() - t0}
    bundle = ParserBundle(tokenizer, space, model_cfg, saved(), info)
    if out_dir is not None:
        bundle.save(out_dir, info)
    return bundle


@functools.lru_cache(maxsize=2)
def _split(data: str | None, limit: int | None, min_count: int):
    """(episodes, texts: every goal and step sentence, tokenizer, label space) of the train
    split: read and built once per process, so that the recipe's runs share them and the
    tokenizer's memo of typo corrections (a run's setup took 10.0 s, 1.7 s now after the first)."""
    eps = tuple(episodes(load_trajectories("train", data, limit)))
    if not eps:
        raise UserError("no training episodes (trajectories without turk_annotations?)")
    texts = tuple([e.goal for e in eps] + [s for e in eps for s in e.steps])
    space = build_label_space([field_values(e.task_type, e.pddl_params) for e in eps])
    return eps, texts, build_tokenizer(texts, min_count), space


def _corpus(cfg: TrainConfig, data):
    """(episodes, texts, tokenizer, label space) of the train split (`_split`)."""
    return _split(None if data is None else str(data), cfg.limit, cfg.min_count)


def _vocabulary(cfg: TrainConfig, model_cfg: ParserConfig, data):
    """(tokenizer, label space, model config sized to them): a pure function of the data, so
    separate runs agree on the vocabulary."""
    _, _, tokenizer, space = _corpus(cfg, data)
    return tokenizer, space, dataclasses.replace(model_cfg, vocab_size=tokenizer.size,
                                                 field_sizes=tuple(space.sizes().items()))


def _pretrain(cfg: TrainConfig, model_cfg: ParserConfig, texts, tokenizer, log):
    examples = [trim(x) for x in sentence_examples(texts, tokenizer, model_cfg.max_len)]
    return pretrain(examples, model_cfg,
                    cfg.pretrain_epochs, cfg.batch_size,
                    functools.partial(_pretrain_step, model_cfg, cfg),
                    cfg.mask_rate, cfg.pretraining_seed, _batches, log)


def pretrain_encoder(cfg: TrainConfig, model_cfg: ParserConfig, data: str | Path | None = None,
                     log: Callable[[str], None] | None = print):
    """(encoder params, history) of `cfg.pretrain_epochs` of masked-word pretraining on the
    train split, for `train(..., encoder=...)`: one pretraining shared by several seeds."""
    if not cfg.pretrain_epochs:
        raise ValueError("pretrain_encoder needs cfg.pretrain_epochs >= 1")
    tokenizer, _, model_cfg = _vocabulary(cfg, model_cfg, data)
    return _pretrain(cfg, model_cfg, _corpus(cfg, data)[1], tokenizer, log)


def param_count(params) -> int:
    return int(sum(np.prod(x.shape) for x in jax.tree_util.tree_leaves(params)))


def shipped_recipe() -> dict[str, list[tuple[TrainConfig, ParserConfig]]]:
    """How the shipped parsers (escape_jax/data/parser) were trained, stage by stage (a later
    stage continues from the previous one's params): the two-mode parser in `.`, two more
    members of the goal+steps ensemble (`member_1` both modes, `member_2` goal+steps only),
    and six goal-only specialists with masked-word pretraining, ensembled with `.` in the
    goal-only mode: `goal` and `goal_1` (3 pretraining epochs each, seeds 0 and 1) and
    `goal_2` .. `goal_5` (seeds 0 .. 3 fine-tuned from one 6-epoch pretraining, seed 0). Seeds
    are offsets added to the run's seed."""
    model = ParserConfig(d_model=96, mlp_dim=192, max_len=192)
    goal_model = dataclasses.replace(model, max_len=64)
    specialist = TrainConfig(epochs=10, learning_rate=3e-3, modes=("goal",))
    recipe = {
        ".": [(TrainConfig(epochs=5, learning_rate=3e-3, stop_after=3), model)],
        "member_1": [(TrainConfig(epochs=6, learning_rate=3e-3, seed=1), model)],
        "member_2": [(TrainConfig(epochs=6, learning_rate=3e-3, seed=2,
                                  modes=("goal+steps",)), model)],
        "goal": [(dataclasses.replace(specialist, pretrain_epochs=3), goal_model)],
        "goal_1": [(dataclasses.replace(specialist, pretrain_epochs=3, seed=1), goal_model)],
    }
    for k in range(4):
        recipe[f"goal_{k + 2}"] = [(dataclasses.replace(specialist, pretrain_epochs=6,
                                                         pretrain_seed=0, seed=k), goal_model)]
    return recipe


def _for_run(cfg: TrainConfig, seed: int) -> TrainConfig:
    """A recipe stage's config for a run with base `seed` (the stage's seeds are offsets)."""
    return dataclasses.replace(cfg, seed=seed + cfg.seed, pretrain_seed=seed + cfg.pretraining_seed)


def _pretraining_key(cfg: TrainConfig, model_cfg: ParserConfig) -> tuple:
    """What a pretraining depends on: runs that agree on it share one (`cli_train`)."""
    return (model_cfg, cfg.pretrain_epochs, cfg.mask_rate, cfg.pretraining_seed, cfg.batch_size,
            cfg.learning_rate, cfg.warmup_steps, cfg.weight_decay, cfg.min_count, cfg.limit)


def _run_stages(stages, out_dir: Path, data, seed: int, encoders: dict) -> ParserBundle:
    """One recipe entry's stages (each continues from the last); `encoders` holds the
    pretrainings already run, by `_pretraining_key`."""
    bundle = None
    for cfg, model_cfg in stages:
        cfg = _for_run(cfg, seed)
        encoder = None
        if cfg.pretrain_epochs:
            key = _pretraining_key(cfg, model_cfg)
            if key not in encoders:
                encoders[key] = pretrain_encoder(cfg, model_cfg, data)[0]
            encoder = encoders[key]
        bundle = train(cfg, model_cfg, data=data, out_dir=out_dir, init=bundle, encoder=encoder)
    return bundle


RECORD_FILE = "recipe.json"


def _data_sha256(data) -> str:
    """sha256 of the training data: the vendored train file, a .jsonl.gz, or a json tree."""
    from escape_jax.alfred.data import DATA_DIR

    path = Path(data) if data is not None else DATA_DIR / "train.jsonl.gz"
    h = hashlib.sha256()
    files = sorted(path.glob("*/*/traj_data.json")) if path.is_dir() else [path]
    for f in files:
        h.update(f.read_bytes())
    return h.hexdigest()


def _code_revision() -> str:
    """The git commit of the checkout the package runs from ('+dirty' with local changes), or
    'unknown' outside a git checkout."""
    import subprocess

    root = Path(__file__).resolve().parents[2]
    try:
        rev = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True,
                             text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--", "escape_jax"], cwd=root,
                               capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return rev + ("+dirty" if dirty else "")


def recipe_record(seed: int = 0, data=None) -> dict:
    """What `escape train parser` trains from: each entry's resolved stage configs, the
    training data's hash and the base seed (the record a bundle is checked against)."""
    def stage(cfg, model_cfg):
        return {"train": dataclasses.asdict(_for_run(cfg, seed)),
                "model": dataclasses.asdict(model_cfg)}

    return {"seed": seed, "data_sha256": _data_sha256(data),
            "entries": {sub: [stage(*st) for st in stages]
                        for sub, stages in shipped_recipe().items()}}


def _jsonable(x):
    return json.loads(json.dumps(x))


def check_record(folder: str | Path, data=None) -> list[str]:
    """The differences between a bundle folder's recipe record and what today's recipe would
    train (by config and data, not by retraining); [] when it matches."""
    path = Path(folder) / RECORD_FILE
    if not path.is_file():
        return [f"{path}: no recipe record (the bundle was not written by escape train parser)"]
    try:
        rec = json.loads(path.read_text())
    except json.JSONDecodeError as e:
        return [f"{path}: not JSON ({e.msg})"]
    want = _jsonable(recipe_record(rec.get("seed", 0), data))
    out = []
    if rec.get("data_sha256") != want["data_sha256"]:
        out.append("training data differs (data_sha256)")
    got = rec.get("entries", {})
    for sub in sorted(set(got) | set(want["entries"])):
        if sub not in got:
            out.append(f"{sub}: missing from the record")
        elif sub not in want["entries"]:
            out.append(f"{sub}: not in today's recipe")
        elif got[sub] != want["entries"][sub]:
            out.append(f"{sub}: stage configs differ")
    return out


def cli_check(folder: str, data: str | None = None) -> int:
    """`escape train parser --check DIR`: does DIR hold what today's recipe would train?"""
    diff = check_record(folder, data)
    if diff:
        print(f"{folder}: does not match today's recipe:\n  " + "\n  ".join(diff))
        return 1
    rec = json.loads((Path(folder) / RECORD_FILE).read_text())
    print(f"{folder}: matches today's recipe (trained by {rec.get('code_revision', '?')} on "
          f"{rec.get('trained_on', '?')} in {rec.get('seconds', '?')} s)")
    return 0


def cli_train(out_dir: str, data: str | None = None, seed: int = 0,
              only: Sequence[str] | None = None) -> int:
    """`escape train parser --out DIR [--data PATH] [--seed S] [--only NAME ...]`: retrains
    the shipped parsers' recipe (or only the named subfolders of it, `.` the two-mode parser)
    into DIR (use it with --parser-dir DIR); specialists that share a pretraining (same
    `_pretraining_key`) run it once. Once DIR holds the two-mode parser, the goal memory of
    the train split is (re)written beside it, encoded as DIR's goal-mode ensemble encodes."""
    recipe = shipped_recipe()
    unknown = sorted(set(only or ()) - set(recipe))
    if unknown:
        raise UserError(f"unknown parser(s) {unknown}; the recipe has {sorted(recipe)}")
    encoders: dict = {}
    t0 = time.time()
    revision = _code_revision()       # at the start: the code that trains, not what follows
    for sub in (s for s in recipe if not only or s in only):
        bundle = _run_stages(recipe[sub], Path(out_dir) / sub, data, seed, encoders)
        print(f"saved parser to {Path(out_dir) / sub} ({param_count(bundle.params)} params; "
              f"{time.time() - t0:.0f} s since the start)")
    if (Path(out_dir) / META_FILE).is_file():  # (re)written for the goal-mode folders now there
        base = load(out_dir)
        max_len = min(load(f).config.max_len for f in folder_for("goal", out_dir))
        path = memory.from_episodes(_corpus(TrainConfig(), data)[0], base.tokenizer,
                                    base.space, max_len).save(out_dir)
        print(f"saved the goal memory to {path}")
    print(f"trained in {time.time() - t0:.0f} s")
    if not only:     # a whole recipe run: record what it came from (`--check` reads it)
        import os
        import platform

        rec = {**recipe_record(seed, data), "code_revision": revision,
               "seconds": round(time.time() - t0), "data": str(data or "vendored train"),
               "trained_on": f"{platform.machine()}, {os.cpu_count()} CPUs, jax "
                             f"{jax.__version__}, {jax.devices()[0].platform}"}
        (Path(out_dir) / RECORD_FILE).write_text(json.dumps(rec, indent=1))
    return 0

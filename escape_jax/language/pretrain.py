"""Masked-word pretraining of the parser's encoder on the train annotations' own text.

FILM's parser starts from BERT; nothing pretrained can be downloaded here, so this is the
in-domain analogue. Every goal and every step-by-step sentence of the train split becomes one
input "<goal> sentence" (the step sentences are ~7x the text a goal-only parser sees, and they
name the objects and receptacles in many contexts); `mask_rate` of its words are hidden (80%
replaced by <unk>, 10% by a random word, 10% kept, as BERT does) and the encoder learns to
restore them through a vocabulary classifier at the hidden tokens (`Parser(...,
mlm_positions=...)`). The parser is then fine-tuned from these encoder parameters
(`train.TrainConfig.pretrain_epochs`).
"""

from __future__ import annotations

from typing import Callable, Sequence

import jax
import jax.numpy as jnp
import numpy as np
import optax

from escape_jax.language.parser import Parser, ParserConfig
from escape_jax.language.tokenizer import STEP_ID, Tokenizer

MLM_HEAD = "mlm_out"


def sentence_examples(texts: Sequence[str], tokenizer: Tokenizer, max_len: int) -> list[np.ndarray]:
    """Token ids of "<goal> sentence" per text that has at least one word."""
    return [tokenizer.encode_episode(t, None, max_len) for t in texts if tokenizer.tokens(t)]


def mask_tokens(ids: np.ndarray, rate: float, vocab_size: int, rng: np.random.Generator):
    """(inputs, targets, weights) of a masked batch: each word token (not padding or a
    special) is chosen with probability `rate`; a chosen token becomes <unk> (80%), a random
    word (10%) or stays (10%), and is a target (weight 1)."""
    word = ids > STEP_ID
    chosen = word & (rng.random(ids.shape) < rate)
    r = rng.random(ids.shape)
    inputs = np.where(chosen & (r < 0.8), 1, ids)
    random_word = rng.integers(STEP_ID + 1, vocab_size, ids.shape)
    inputs = np.where(chosen & (r >= 0.8) & (r < 0.9), random_word, inputs)
    return inputs.astype(np.int32), ids.astype(np.int32), chosen.astype(np.float32)


def targets_at(targets: np.ndarray, weights: np.ndarray, rate: float):
    """(positions, targets, weights), each (K,), of the tokens with weight > 0 (flat indices
    into the batch), the spare slots pointing at token 0 with weight 0. K depends only on the
    batch's shape, so each length bucket compiles one step: the mean count of hidden words
    plus six standard deviations, rounded up to 64; a batch with more (never seen) takes
    every position."""
    pos = np.flatnonzero(weights)
    n = weights.size
    k = min(n, -(-int(n * rate + 6 * np.sqrt(n * rate * (1 - rate)) + 1) // 64) * 64)
    k = n if len(pos) > k else k
    out = (np.zeros(k, np.int32), np.zeros(k, np.int32), np.zeros(k, np.float32))
    for o, v in zip(out, (pos, targets.reshape(-1)[pos], weights.reshape(-1)[pos])):
        o[:len(pos)] = v
    return out


def mlm_loss_fn(model: Parser):
    def loss(params, inputs, positions, targets, weights, key):
        logits = model.apply({"params": params}, inputs, train=True, mlm_positions=positions,
                             rngs={"dropout": key})
        ce = optax.softmax_cross_entropy_with_integer_labels(logits, targets)
        return jnp.sum(ce * weights) / jnp.maximum(jnp.sum(weights), 1.0)
    return loss


def pretrain(examples: list[np.ndarray], model_cfg: ParserConfig, epochs: int, batch_size: int,
             step_for: Callable[[int], tuple[Callable, Callable]],
             mask_rate: float, seed: int, batches: Callable,
             log: Callable[[str], None] | None = print):
    """Encoder + MLM head params after `epochs` passes over `examples` (length-bucketed
    batches from `batches(xs, ys, batch_size, rng)`; `step_for(total_steps)` gives (init,
    step): the optimiser state's init and the step on `mlm_loss_fn`, whose compilations the
    caller shares between pretrainings of one config). Returns (params, history)."""
    model = Parser(model_cfg)
    key = jax.random.PRNGKey(seed + 10_000)   # apart from the fine-tuning run's streams
    key, init_key = jax.random.split(key)
    params = jax.jit(lambda k, x: model.init(k, x, mlm_positions=jnp.zeros(1, jnp.int32)))(
        init_key, jnp.zeros((1, 32), jnp.int32))["params"]
    dummy = [np.zeros(1, np.int32)] * len(examples)
    steps_per_epoch = sum(-(-n // batch_size) for n in
                          np.unique([len(x) for x in examples], return_counts=True)[1])
    init_opt, step = step_for(steps_per_epoch * epochs)
    opt_state = init_opt(params)

    rng = np.random.default_rng([seed, 10_000])
    history = []
    for epoch in range(epochs):
        ls, ns = [], []
        for ids, _, w in batches(examples, dummy, batch_size, rng):
            inputs, targets, weights = mask_tokens(ids, mask_rate, model_cfg.vocab_size, rng)
            weights = weights * w[:, None]           # padded rows carry no target
            key, sub = jax.random.split(key)
            params, opt_state, l = step(params, opt_state, inputs,
                                        *targets_at(targets, weights, mask_rate), sub)
            ls.append(l), ns.append(float(weights.sum()))
        ls = np.asarray(jnp.stack(ls))
        rec = {"epoch": epoch + 1, "mlm_loss": float(np.dot(ls, ns) / max(sum(ns), 1.0))}
        history.append(rec)
        if log:
            log(f"pretrain epoch {epoch + 1}/{epochs} masked-word loss {rec['mlm_loss']:.4f}")
    return params, history


def with_encoder(params, pretrained):
    """`params` (a parser's) with every subtree that `pretrained` also holds replaced by the
    pretrained one (the MLM head is dropped; the field queries and heads stay fresh)."""
    out = dict(params)
    shapes = lambda t: jax.tree_util.tree_map(np.shape, t)
    for name, sub in pretrained.items():
        if name == MLM_HEAD:
            continue
        if name not in out:
            raise ValueError(f"pretrained encoder has {name!r}, which the parser lacks")
        if shapes(out[name]) != shapes(sub):
            raise ValueError(f"pretrained {name!r} does not match the parser's shapes")
        out[name] = sub
    return out

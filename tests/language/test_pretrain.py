"""Masked-word pretraining: the masking rule, its effect on the encoder, and its errors."""

import dataclasses

import jax
import numpy as np
import pytest

from escape_jax.language.parser import ParserConfig
from escape_jax.language.pretrain import mask_tokens, with_encoder
from escape_jax.language.tokenizer import STEP_ID
from escape_jax.language.train import TrainConfig, pretrain_encoder, train


def same_params(a, b) -> bool:
    return all(np.array_equal(x, y) for x, y in zip(jax.tree_util.tree_leaves(a.params),
                                                    jax.tree_util.tree_leaves(b.params)))


def test_mask_tokens_hides_only_words_at_the_rate():
    rng = np.random.default_rng(0)
    ids = rng.integers(STEP_ID + 1, 500, (64, 32))
    ids[:, 0], ids[:, -8:] = 2, 0                       # <goal> first, padding last
    inputs, targets, w = mask_tokens(ids, 0.15, 500, np.random.default_rng(1))
    assert np.array_equal(targets, ids)
    assert not w[:, 0].any() and not w[:, -8:].any()    # specials and padding never targets
    assert abs(w[:, 1:-8].mean() - 0.15) < 0.02
    changed = inputs != ids
    assert not (changed & (w == 0)).any()                # only chosen tokens change
    assert 0.75 < (inputs[w > 0] == 1).mean() < 0.85     # ~80% of them become <unk>
    again = mask_tokens(ids, 0.15, 500, np.random.default_rng(1))
    assert all(np.array_equal(a, b) for a, b in zip((inputs, targets, w), again))


def test_pretraining_lowers_its_loss_and_starts_the_parser_from_it():
    cfg = TrainConfig.tiny(limit=12, modes=("goal",), pretrain_epochs=3, learning_rate=5e-3)
    a = train(cfg, ParserConfig.tiny(), log=None)
    hist = [h["mlm_loss"] for h in a.info["pretrain_history"]]
    assert len(hist) == 3 and hist[-1] < hist[0]
    plain = train(TrainConfig.tiny(limit=12, modes=("goal",)), ParserConfig.tiny(), log=None)
    assert not np.allclose(a.params["Embed_0"]["embedding"], plain.params["Embed_0"]["embedding"])
    assert "mlm_out" not in a.params and set(a.params) == set(plain.params)
    b = train(cfg, ParserConfig.tiny(), log=None)       # deterministic, pretraining included
    assert same_params(a, b)
    # one pretraining shared by several fine-tuning runs gives exactly the same parser
    enc, _ = pretrain_encoder(cfg, ParserConfig.tiny(), log=None)
    plain_cfg = TrainConfig.tiny(limit=12, modes=("goal",), learning_rate=5e-3)
    c = train(plain_cfg, ParserConfig.tiny(), log=None, encoder=enc)
    assert c.info["shared_encoder"] and not a.info["shared_encoder"]
    assert same_params(a, c)
    d = train(cfg, ParserConfig.tiny(), log=None, encoder=enc)   # stands for cfg's pretraining
    assert same_params(a, d)
    other = pretrain_encoder(dataclasses.replace(cfg, pretrain_seed=5), ParserConfig.tiny(),
                             log=None)[0]
    assert not np.array_equal(other["Embed_0"]["embedding"], enc["Embed_0"]["embedding"])
    with pytest.raises(ValueError, match="pretrain_epochs >= 1"):
        pretrain_encoder(plain_cfg, ParserConfig.tiny(), log=None)


def test_with_encoder_refuses_mismatched_trees():
    params = {"Embed_0": {"embedding": np.zeros((5, 4))}, "queries": np.zeros((2, 4))}
    enc = {"Embed_0": {"embedding": np.ones((5, 4))}, "mlm_out": {"kernel": np.zeros((4, 5))}}
    out = with_encoder(params, enc)
    assert out["Embed_0"]["embedding"].sum() == 20 and "mlm_out" not in out
    with pytest.raises(ValueError, match="lacks"):
        with_encoder(params, {"Block_9": {}})
    with pytest.raises(ValueError, match="shapes"):
        with_encoder(params, {"Embed_0": {"embedding": np.ones((6, 4))}})
    with pytest.raises(ValueError, match="pretrain_epochs"):
        TrainConfig(pretrain_epochs=-1)


def test_the_masked_word_loss_scores_only_the_hidden_words_and_equals_the_full_one():
    """Gathering the hidden tokens before the vocabulary classifier changes the cost only."""
    import jax.numpy as jnp
    import optax

    from escape_jax.language.parser import Parser
    from escape_jax.language.pretrain import mlm_loss_fn, targets_at

    cfg = ParserConfig.tiny(vocab_size=40)
    rng = np.random.default_rng(0)
    ids = rng.integers(STEP_ID + 1, 40, (4, 8))
    ids[:, 0], ids[2, 5:] = 2, 0
    inputs, targets, w = mask_tokens(ids, 0.3, 40, rng)
    pos, tgt, wk = targets_at(targets, w, 0.3)
    assert len(pos) == 32 and wk.sum() == w.sum() > 0          # min(batch, 64-multiple)
    assert len(targets_at(np.zeros((64, 32)), np.ones((64, 32)), 0.15)[0]) == 64 * 32
    assert len(targets_at(np.zeros((64, 32)), np.zeros((64, 32)), 0.15)[0]) == 448
    assert np.array_equal(tgt[:int(wk.sum())], ids.reshape(-1)[w.reshape(-1) > 0])
    model = Parser(cfg)
    params = model.init(jax.random.PRNGKey(0), jnp.zeros((1, 8), jnp.int32),
                        mlm_positions=jnp.zeros(1, jnp.int32))["params"]
    key = jax.random.PRNGKey(1)
    gathered = mlm_loss_fn(model)(params, inputs, pos, tgt, wk, key)
    every = model.apply({"params": params}, inputs, train=True, rngs={"dropout": key},
                        mlm_positions=jnp.arange(ids.size))          # all tokens scored
    ce = optax.softmax_cross_entropy_with_integer_labels(every, targets.reshape(-1))
    full = np.sum(np.asarray(ce) * w.reshape(-1)) / w.sum()
    np.testing.assert_allclose(float(gathered), full, rtol=1e-5)

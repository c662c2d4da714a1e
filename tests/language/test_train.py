"""Training: same seed => same params; a different seed differs; saved bundles reload."""

import dataclasses
import json

import jax
import numpy as np
import pytest

from escape_jax.language.bundle import ParserFileError, load
from escape_jax.language.parser import ParserConfig
from escape_jax.language.train import TrainConfig, train

CFG = TrainConfig.tiny(limit=12, modes=("goal",))
MODEL = ParserConfig.tiny()


def leaves(b):
    return [np.asarray(x) for x in jax.tree_util.tree_leaves(b.params)]


@pytest.fixture(scope="module")
def trained():
    return train(CFG, MODEL, log=None)


def test_same_seed_same_params(trained):
    """Also across the per-process cache of the tokenised split: a fresh read gives the same."""
    from escape_jax.language.train import _split

    _split.cache_clear()
    again = train(CFG, MODEL, log=None)
    assert all(np.array_equal(a, b) for a, b in zip(leaves(trained), leaves(again)))
    assert trained.info["history"][0]["loss"] == again.info["history"][0]["loss"]


def test_save_load_roundtrip_and_corruption(trained, tmp_path):
    folder = trained.save(tmp_path / "p")
    back = load(folder)
    assert all(np.array_equal(a, b) for a, b in zip(leaves(trained), leaves(back)))
    goals = ["Put the apple in the fridge.", "Turn on the lamp while holding the book."]
    assert trained.predict(goals, [None, None])[0] == back.predict(goals, [None, None])[0]
    blob = (folder / "params.msgpack").read_bytes()
    (folder / "params.msgpack").write_bytes(blob[:-10])
    with pytest.raises(ParserFileError, match="corrupt"):
        load(folder)
    (folder / "meta.json").write_text("{not json")
    with pytest.raises(ParserFileError, match="not valid JSON"):
        load(folder)
    with pytest.raises(ParserFileError, match="missing"):
        load(tmp_path / "nowhere")
    folder = trained.save(tmp_path / "q")            # params of another config: flax's check
    meta = json.loads((folder / "meta.json").read_text())
    meta["config"]["mlp_dim"] *= 2
    (folder / "meta.json").write_text(json.dumps(meta))
    with pytest.raises(ParserFileError, match="q: its params do not fit the config"):
        load(folder).predict(goals, [None, None])


def test_bad_configs():
    with pytest.raises(ValueError, match="modes"):
        TrainConfig(modes=("speech",))
    with pytest.raises(ValueError, match="divisible"):
        ParserConfig(d_model=10, num_heads=4)
    with pytest.raises(ValueError, match="ema_decay"):
        TrainConfig(ema_decay=1.0)


def test_the_moving_average_is_saved_and_leaves_training_unchanged(tmp_path):
    """With ema_decay the saved params are the average; the raw params the epochs see are
    those of the same run without it, bit for bit."""
    from escape_jax.language.train import _ema_update

    e, p = {"w": np.zeros(2, np.float32)}, {"w": np.ones(2, np.float32)}
    np.testing.assert_allclose(_ema_update(e, p, 0.99, 0)["w"], 0.9)     # ramp: 1/10 kept
    np.testing.assert_allclose(_ema_update(e, p, 0.5, 1000)["w"], 0.5)   # then the decay
    snaps = {}
    cfg = dataclasses.replace(CFG, epochs=2, ema_decay=0.9)
    out = train(cfg, MODEL, log=None, out_dir=tmp_path / "p",
                on_epoch=lambda epoch, bundles: snaps.__setitem__(epoch, bundles))
    assert sorted(snaps) == [1, 2] and set(snaps[2]) == {"raw", "ema"}
    assert all(np.array_equal(a, b) for a, b in zip(leaves(out), leaves(snaps[2]["ema"])))
    assert all(np.array_equal(a, b) for a, b in zip(leaves(out), leaves(load(tmp_path / "p"))))
    assert not all(np.array_equal(a, b) for a, b in zip(leaves(out), leaves(snaps[2]["raw"])))
    plain = train(dataclasses.replace(cfg, ema_decay=0.0), MODEL, log=None)
    assert all(np.array_equal(a, b) for a, b in zip(leaves(plain), leaves(snaps[2]["raw"])))


def test_member_folders_join_the_ensemble(trained, tmp_path):
    from escape_jax.language.bundle import Ensemble, folder_for, shipped

    base = trained.save(tmp_path / "p")
    assert folder_for("goal+steps", base) == [base]
    other = train(TrainConfig.tiny(limit=12, modes=("goal",), seed=1), MODEL, log=None)
    other.save(base / "member_1")
    trained.save(base / "goal")
    assert folder_for("goal+steps", base) == [base, base / "member_1"]
    assert folder_for("goal", base) == [base / "goal", base]
    other.save(base / "goal_1")
    assert folder_for("goal", base) == [base / "goal", base / "goal_1", base]
    ens = shipped("goal+steps", base)
    assert isinstance(ens, Ensemble) and len(ens.members) == 2
    goals = ["Put the apple in the fridge.", "Turn on the lamp while holding the book."]
    fields, probs = ens.predict(goals, [None, None])
    assert len(fields) == 2 and set(fields[0]) == set(trained.predict(goals, [None, None])[0][0])
    assert np.all((probs > 0) & (probs <= 1))


def test_the_recipe_describes_the_shipped_parsers_and_shares_one_pretraining():
    import json

    from escape_jax.language.bundle import PARSER_DIR
    from escape_jax.language.train import _for_run, _pretraining_key, shipped_recipe

    recipe = shipped_recipe()
    assert set(recipe) == {p.name for p in PARSER_DIR.iterdir() if p.is_dir()} | {"."}
    for sub, stages in recipe.items():
        cfg, model_cfg = stages[-1]
        meta = json.loads((PARSER_DIR / sub / "meta.json").read_text())
        assert ParserConfig.from_json(meta["config"]).max_len == model_cfg.max_len
        saved = meta["info"].get("train_config")
        if saved is None:    # the first parser predates the recorded config
            continue
        want = {k: list(v) if isinstance(v, tuple) else v      # as a seed-0 run resolves it
                for k, v in dataclasses.asdict(_for_run(cfg, 0)).items()}
        assert {k: v for k, v in saved.items() if k in want} == {k: want[k] for k in saved}
    keys = {sub: _pretraining_key(_for_run(s[-1][0], 5), s[-1][1]) for sub, s in recipe.items()
            if s[-1][0].pretrain_epochs}
    assert len({keys[f"goal_{k}"] for k in range(2, 6)}) == 1          # one 6-epoch run
    assert len({keys["goal"], keys["goal_1"], keys["goal_2"]}) == 3


def test_training_rows_are_cut_to_their_bucket_without_changing_the_model(trained):
    """Padding is masked: a goal cut to its 8-token bucket gets the logits it gets at the
    tokenizer's 32, so the fine buckets make training cheaper, not different."""
    from escape_jax.language.parser import Parser
    from escape_jax.language.train import bucket_length, trim

    assert [bucket_length(n) for n in (1, 8, 9, 32, 33, 64, 65, 192)] == \
        [8, 8, 16, 32, 64, 64, 96, 192]
    row = trained.tokenizer.encode_episode("Put a washed apple in the fridge.", None, 64)
    cut = trim(row)
    assert len(row) == 32 and len(cut) == 8 and np.array_equal(cut, row[:8])
    model = Parser(trained.config)
    full = model.apply({"params": trained.params}, row[None])
    short = model.apply({"params": trained.params}, cut[None])
    for f in full:
        np.testing.assert_allclose(full[f], short[f], rtol=1e-4, atol=1e-5)



def test_the_shared_step_updates_as_optax_adamw_with_its_schedule_inside():
    """The step takes the learning rate as an argument, so that runs of any length share it;
    its params equal, to the bit, those of the step it replaced (optax's adamw with the
    schedule compiled in), so the recipe's parsers are unchanged."""
    import jax.numpy as jnp
    import optax

    from escape_jax.language.parser import Parser
    from escape_jax.language.train import (_loss_fn, _train_step, _vocabulary, decay_mask,
                                           make_schedule)

    cfg, total = TrainConfig.tiny(limit=10, warmup_steps=3), 9
    _, _, model_cfg = _vocabulary(cfg, MODEL, None)
    loss = _loss_fn(Parser(model_cfg), cfg.label_smoothing, model_cfg.field_sizes)
    old_tx = optax.chain(optax.clip_by_global_norm(1.0),
                         optax.adamw(make_schedule(cfg, total), weight_decay=cfg.weight_decay,
                                     mask=decay_mask))

    @jax.jit
    def old_step(params, state, *batch):
        g = jax.grad(lambda p: loss(p, *batch)[0])(params)
        upd, state = old_tx.update(g, state, params)
        return optax.apply_updates(params, upd), state

    params = Parser(model_cfg).init(jax.random.PRNGKey(0), jnp.zeros((1, 8), jnp.int32))["params"]
    init, step = _train_step(model_cfg, cfg, total)
    new, new_state, old, old_state = params, init(params), params, old_tx.init(params)
    rng = np.random.default_rng(0)
    for t in range(total + 2):   # warm-up, cosine and past the end
        batch = (rng.integers(4, model_cfg.vocab_size, (4, 8)).astype(np.int32),
                 np.zeros((4, len(model_cfg.field_sizes)), np.int32), np.ones(4, np.float32),
                 jax.random.PRNGKey(t))
        new, new_state, *_ = step(new, new_state, *batch)
        old, old_state = old_step(old, old_state, *batch)
        assert new_state[0] == t + 1
        for a, b in zip(jax.tree_util.tree_leaves(new), jax.tree_util.tree_leaves(old)):
            assert np.array_equal(np.asarray(a), np.asarray(b))
    first = lambda p: np.asarray(jax.tree_util.tree_leaves(p)[0])
    assert not np.array_equal(first(new), first(params))


def test_runs_of_different_lengths_share_the_compiled_steps():
    """A longer run adds no compilation, and its schedule is still its own (other params)."""
    from escape_jax.language.train import _optimiser_config, _shared_train_step, _vocabulary

    cfg = TrainConfig.tiny(limit=10, modes=("goal",), seed=5)
    one = train(cfg, MODEL, log=None)
    _, _, model_cfg = _vocabulary(cfg, MODEL, None)
    step = _shared_train_step(model_cfg, _optimiser_config(cfg))[1]
    compiled = step._cache_size()
    two = train(dataclasses.replace(cfg, epochs=2, stop_after=1), MODEL, log=None)
    assert step._cache_size() == compiled > 0
    assert not all(np.array_equal(a, b) for a, b in zip(leaves(one), leaves(two)))


def test_the_shipped_parser_is_what_todays_recipe_trains(tmp_path):
    """The shipped bundle's record (escape train parser --check) matches the recipe's config
    and the vendored train data; a changed record is caught by name."""
    import json
    import shutil

    from escape_jax.language.bundle import PARSER_DIR
    from escape_jax.language.train import RECORD_FILE, check_record

    assert check_record(PARSER_DIR) == []
    rec = json.loads((PARSER_DIR / RECORD_FILE).read_text())
    assert rec["code_revision"] and rec["seconds"] > 0 and "CPUs" in rec["trained_on"]
    shutil.copy(PARSER_DIR / RECORD_FILE, tmp_path / RECORD_FILE)
    rec["entries"]["member_1"][0]["train"]["learning_rate"] = 1e-3
    rec["data_sha256"] = "0" * 64
    (tmp_path / RECORD_FILE).write_text(json.dumps(rec))
    assert check_record(tmp_path) == ["training data differs (data_sha256)",
                                      "member_1: stage configs differ"]
    assert "no recipe record" in check_record(tmp_path / "none")[0]

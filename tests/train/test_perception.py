import jax
import numpy as np
import pytest

from escape_jax.train.checkpoint import CheckpointError
from escape_jax.train.config import PerceptionTrainConfig
from escape_jax.train.perception import train

CFG = PerceptionTrainConfig.tiny(steps=4, checkpoint_every=2)


@pytest.fixture(scope="module")
def data(toy_data):
    return toy_data


@pytest.fixture(scope="module")
def runs(data, tmp_path_factory):
    """An uninterrupted run and one stopped midway then resumed (one compile for both)."""
    root = tmp_path_factory.mktemp("runs")
    full = train(CFG, data, root / "full", quiet=True)
    train(CFG, data, root / "split", stop_after=2, quiet=True)
    resumed = train(CFG, data, root / "split", resume=True, quiet=True)
    return root, full, resumed


def test_resume_is_bit_for_bit(runs):
    root, full, resumed = runs
    assert int(resumed.step) == 4
    for a, b in zip(jax.tree.leaves(full.params), jax.tree.leaves(resumed.params)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    assert (root / "full" / "loss.png").exists()
    rows = (root / "full" / "metrics.jsonl").read_text().splitlines()
    assert len(rows) == 4 and '"frames_per_s"' in rows[0]


def test_mismatched_or_existing_or_corrupt_checkpoints(runs, data):
    root, _, _ = runs
    with pytest.raises(CheckpointError, match="lr"):
        train(PerceptionTrainConfig.tiny(steps=4, checkpoint_every=2, lr=1e-3), data,
              root / "full", resume=True, quiet=True)
    with pytest.raises(ValueError, match="already holds checkpoints"):
        train(CFG, data, root / "full", quiet=True)
    for f in (root / "split" / "checkpoints" / "4" / "state").rglob("*"):
        if f.is_file() and f.stat().st_size > 64:
            f.write_bytes(b"garbage" * 10)
    with pytest.raises(CheckpointError, match="cannot read checkpoint"):
        train(CFG, data, root / "split", resume=True, quiet=True)


def test_monitor_trains_on_predicted_maps_and_resumes(runs, data, tmp_path):
    from escape_jax.model.config import MappingConfig
    from escape_jax.train.config import MonitorTrainConfig
    from escape_jax.train.monitor import predicted_crops, train_monitor

    _, perception, _ = runs
    mcfg = MappingConfig.tiny()
    cfg = MonitorTrainConfig.tiny(steps=4, checkpoint_every=2)
    from escape_jax.records import TrajectoryDataset
    items, crops = predicted_crops(TrajectoryDataset(data), perception.params, mcfg, cfg.crop,
                                   cfg.crop_trajectories, cfg.crop_frames)
    assert crops.shape == (len(items), cfg.crop, cfg.crop, 87) and crops.dtype == np.uint8
    assert crops.std() > 0                        # probabilities of a model, not a constant
    kw = dict(perception=(perception.params, mcfg), quiet=True)
    full = train_monitor(cfg, data, tmp_path / "m1", **kw)
    train_monitor(cfg, data, tmp_path / "m2", stop_after=2, **kw)
    resumed = train_monitor(cfg, data, tmp_path / "m2", resume=True, **kw)
    for a, b in zip(jax.tree.leaves(full.params), jax.tree.leaves(resumed.params)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    with pytest.raises(ValueError, match="perception"):
        train_monitor(cfg, data, tmp_path / "m3", quiet=True)
    label = MonitorTrainConfig.tiny(steps=2, checkpoint_every=2, map_source="label")
    train_monitor(label, data, tmp_path / "m4", grid=16, quiet=True)
    with pytest.raises(ValueError, match="map_source"):
        MonitorTrainConfig.tiny(map_source="depth")


def test_export_and_load_params(runs, tmp_path):
    from escape_jax.train.checkpoint import export_params, load_params, read_meta
    from escape_jax.train.perception import compiled_step, init_state
    from escape_jax.model.config import MappingConfig

    root, full, _ = runs
    mcfg = MappingConfig.tiny()
    like = init_state(mcfg, CFG, compiled_step(mcfg, CFG)[1])
    out = export_params(root / "full", tmp_path / "shipped", like)
    params, meta = load_params(out, like.params)
    assert read_meta(out)["step"] == 4 and meta["kind"] == "perception"
    for a, b in zip(jax.tree.leaves(full.params), jax.tree.leaves(params)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    with pytest.raises(CheckpointError, match="no such checkpoint"):
        load_params(tmp_path / "nowhere", like.params)
    again = export_params(root / "full", out, like, name="run 4")  # replaced whole, named
    assert read_meta(again)["step"] == 4 and read_meta(again)["name"] == "run 4"
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "notes.txt").write_text("keep me")
    with pytest.raises(CheckpointError, match="not an exported checkpoint"):
        export_params(root / "full", tmp_path / "other", like)
    assert (tmp_path / "other" / "notes.txt").read_text() == "keep me"


def test_init_starts_from_an_exported_run(runs, tmp_path):
    import dataclasses

    from escape_jax.model.config import MappingConfig
    from escape_jax.train.checkpoint import export_params
    from escape_jax.train.perception import compiled_step, init_state

    root, full, _ = runs
    mcfg = MappingConfig.tiny()
    tx = compiled_step(mcfg, CFG)[1]
    out = export_params(root / "full", tmp_path / "stage1", init_state(mcfg, CFG, tx))
    tuned = dataclasses.replace(CFG, init=str(out))
    # soft pooling has the same params; a class_embed table is new and keeps its init
    start = init_state(MappingConfig.tiny(pooling="soft", class_embed=True), tuned, tx)
    grounder = start.params["params"]["grounder"]
    assert grounder.pop("class_embed").shape == (87, 16)
    for a, b in zip(jax.tree.leaves(full.params), jax.tree.leaves(start.params)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    assert int(start.step) == 0
    with pytest.raises(CheckpointError, match="embed_dim"):
        init_state(MappingConfig.tiny(embed_dim=32), tuned, tx)
    # the other way round, the class_embed table would be dropped: refused, not ignored
    from escape_jax.train.checkpoint import save_params
    from escape_jax.train.perception import run_meta

    richer = MappingConfig.tiny(pooling="soft", class_embed=True)
    fine = save_params(tmp_path / "stage2", start.params, run_meta(CFG, richer, "data"), 0)
    with pytest.raises(CheckpointError, match="class_embed"):
        init_state(mcfg, dataclasses.replace(CFG, init=str(fine)), tx)
    with pytest.raises(CheckpointError, match="no meta.json"):
        init_state(mcfg, dataclasses.replace(CFG, init=str(tmp_path / "nowhere")), tx)
    # Table 2's removals start from the same export and leave out the removed block only
    for key, block in (("use_ome", "ome"), ("use_mru", "mru")):
        cut = init_state(MappingConfig.tiny(**{key: False}), tuned, tx).params
        flat = {jax.tree_util.keystr(k): v
                for k, v in jax.tree_util.tree_flatten_with_path(full.params)[0]}
        kept = jax.tree_util.tree_flatten_with_path(cut)[0]
        assert len(kept) < len(flat) and not any(f"['{block}']" in jax.tree_util.keystr(k)
                                                 for k, _ in kept)
        for k, v in kept:
            np.testing.assert_array_equal(np.asarray(v), np.asarray(flat[jax.tree_util.keystr(k)]))


def test_soft_dice_counts_present_classes_only():
    import jax.numpy as jnp

    from escape_jax.train.perception import soft_dice

    labels = jnp.zeros((4, 4, 3), bool).at[:2, :2, 0].set(True)
    right = jnp.where(labels, 20.0, -20.0)
    assert float(soft_dice(right, labels, (0, 1))) < 1e-3        # class 0 right, 1-2 absent
    wrong = jnp.where(labels, -20.0, 20.0)
    assert float(soft_dice(wrong, labels, (0, 1))) > 0.9
    assert float(soft_dice(wrong, jnp.zeros_like(labels), (0, 1))) == 0.0   # none present


def test_image_objective_trains_only_the_2d_path(data, tmp_path):
    from escape_jax import mapping
    from escape_jax.model.config import MappingConfig
    from escape_jax.config import SimConfig
    from escape_jax.records import TrajectoryDataset, batched_renderer
    from escape_jax.train.perception import batch_at, frame_loss, image_trainable

    mcfg = MappingConfig.tiny(class_embed=True)
    cfg = PerceptionTrainConfig.tiny(objective="image", batch=4, steps=6, lr=1e-2, warmup=1,
                                     checkpoint_every=6)
    sim = SimConfig.default(resolution=mcfg.image_size)
    first = batch_at(TrajectoryDataset(data), 0, cfg, sim, mcfg, batched_renderer(sim), None)
    assert set(first) == {"rgb", "semantic"} and first["rgb"].shape[:1] == (4,)
    start = mapping.init_params(cfg.seed, mcfg)
    loss = jax.jit(lambda p: jax.vmap(lambda r, s: frame_loss(p, mcfg, cfg, r, s))(
        first["rgb"], first["semantic"]).mean())
    end = train(cfg, data, tmp_path / "img", mcfg=mcfg, quiet=True)
    assert loss(end.params) < loss(start)
    flat = lambda t: jax.tree_util.tree_flatten_with_path(t)[0]  # noqa: E731
    for (path, a), (_, b), (_, on) in zip(flat(start), flat(end.params),
                                          flat(image_trainable(start))):
        same = np.array_equal(np.asarray(a), np.asarray(b))
        assert same != on, jax.tree_util.keystr(path)    # frozen: untouched (no weight decay)
    rows = (tmp_path / "img" / "metrics.jsonl").read_text()
    assert '"l_img"' in rows and '"l_map"' not in rows
    with pytest.raises(ValueError, match="class_embed"):
        train(cfg, data, tmp_path / "img2", mcfg=MappingConfig.tiny(), quiet=True)
    with pytest.raises(ValueError, match="objective"):
        PerceptionTrainConfig.tiny(objective="depth")


def test_resume_accepts_a_config_field_added_since_at_its_default(data, tmp_path):
    import json

    train(CFG, data, tmp_path / "old", stop_after=2, quiet=True)
    meta_file = tmp_path / "old" / "checkpoints" / "2" / "meta" / "metadata"
    meta = json.loads(meta_file.read_text())
    del meta["train"]["objective"]               # as written before the field existed
    meta_file.write_text(json.dumps(meta))
    assert int(train(CFG, data, tmp_path / "old", resume=True, quiet=True).step) == 4
    with pytest.raises(CheckpointError, match="objective"):   # not its default: a mismatch
        train(PerceptionTrainConfig.tiny(steps=6, checkpoint_every=2, objective="image"), data,
              tmp_path / "old", resume=True, quiet=True)

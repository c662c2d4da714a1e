"""The lift readout's calibration (`train/calibrate.py`): the fit finds the threshold the
evidence carries, and `calibrate` changes the readout's gains and biases alone."""

import dataclasses
import json

import jax
import numpy as np
import pytest

from escape_jax import mapping
from escape_jax.errors import UserError
from escape_jax.model.config import MappingConfig
from escape_jax.train.calibrate import calibrate, fit_readout, iou_bias, readout_miou
from escape_jax.train.checkpoint import read_meta, save_params
from escape_jax.eval.run_perception import load_perception

LIFT = MappingConfig.tiny(depth_bins=8, class_embed=True, lift=True)


def test_fit_finds_the_threshold_of_the_evidence():
    rng = np.random.default_rng(0)
    e = rng.uniform(0, 1, (4000, 3)).astype(np.float32)
    y = e > np.array([0.2, 0.5, 0.8])                 # class c is present above its threshold
    off = np.full_like(e, -7.0)                       # a map head that predicts nothing
    gain, bias, before, after = fit_readout(e, off, y, np.full(3, 8.0), np.zeros(3),
                                            pos_weight=1.0, iters=2000, lr=0.1)
    assert after < before / 3
    np.testing.assert_allclose((7.0 - bias) / gain, [0.2, 0.5, 0.8], atol=0.03)


def test_the_iou_bias_cuts_where_the_classes_separate():
    rng = np.random.default_rng(1)
    e = rng.uniform(0, 1, (3000, 2)).astype(np.float32)
    y = e > np.array([0.3, 0.7])
    y[:, 1] ^= rng.uniform(size=3000) < 0.05          # class 1 is noisy
    off, gain = np.full_like(e, -2.0), np.full(2, 10.0)
    bias = iou_bias(e, off, y, gain, np.zeros(2))
    np.testing.assert_allclose((2.0 - bias[0]) / gain[0], 0.3, atol=0.005)   # exact for class 0
    assert readout_miou(e[:, :1], off[:, :1], y[:, :1], gain[:1], bias[:1]) == 1.0
    for b in (bias[1] - 0.5, bias[1] + 0.5):          # no other cut does better on the rows
        assert readout_miou(e[:, 1:], off[:, 1:], y[:, 1:], gain[1:], np.array([b])) <= \
            readout_miou(e[:, 1:], off[:, 1:], y[:, 1:], gain[1:], bias[1:])
    untouched = iou_bias(e, off, np.zeros_like(y), gain, np.array([0.5, -0.5]))
    np.testing.assert_array_equal(untouched, [0.5, -0.5])   # no positive rows: as given


def test_the_held_out_miou_counts_a_class_predicted_where_it_never_occurs():
    """As the evaluation scores a map: class 0 exact (IoU 1), class 1 never labelled but
    predicted on one row (IoU 0), class 2 neither (not counted): 0.5."""
    e = np.array([[1.0, 1.0, 0.0], [0.0, 0.0, 0.0]], np.float32)
    y = np.array([[True, False, False], [False, False, False]])
    off, gain = np.full_like(e, -0.5), np.ones(3)
    assert readout_miou(e, off, y, gain, np.zeros(3)) == 0.5
    assert readout_miou(e, off, y, gain, np.array([0.0, -1.0, 0.0])) == 1.0


def test_calibrate_changes_only_the_readout_and_records_itself(toy_data, tmp_path):
    params = mapping.init_params(0, LIFT)
    meta = {"kind": "perception", "mapping": dataclasses.asdict(LIFT),
            "step": 3}
    src = save_params(tmp_path / "src", params, meta, 3)
    info = calibrate(src, toy_data, tmp_path / "cal", trajectories=1, holdout=1,
                     pos_weights=(1.0, 4.0), quiet=True, iou_cut=True)
    assert info["rows"] > 0 and all(f["loss_after"] < f["loss_before"] for f in info["fits"])
    assert [(f["pos_weight"], f["bias"]) for f in info["fits"]] == [
        (1.0, "bce"), (1.0, "iou"), (4.0, "bce"), (4.0, "iou")]
    assert info["holdout_miou"] == max(f["holdout_miou"] for f in info["fits"]) > \
        info["holdout_miou_before"]                # a fit beats the untrained readout here
    new, _, new_meta = load_perception(tmp_path / "cal")
    assert new_meta["calibration"]["pos_weight"] == info["pos_weight"]
    assert read_meta(tmp_path / "cal")["step"] == 3
    for (path, a), b in zip(jax.tree_util.tree_flatten_with_path(params)[0], jax.tree.leaves(new)):
        name = jax.tree_util.keystr(path)
        changed = not np.array_equal(np.asarray(a), np.asarray(b))
        assert changed == (name in ("['params']['lift_readout']['bias']",
                                    "['params']['lift_readout']['gain']")), name


def test_calibrate_keeps_the_start_when_no_fit_beats_it(toy_data, tmp_path):
    """A start that predicts every class everywhere (bias +10) has a held-out mIoU above 0; a
    positive weight of 1e-3 fits a readout that predicts nothing (0): the readout the
    checkpoint came with stays, unchanged to the bit."""
    params = mapping.init_params(0, LIFT)
    r = params["params"]["lift_readout"]
    params["params"]["lift_readout"] = {**r, "bias": r["bias"] + 10.0}
    src = save_params(tmp_path / "src", params, {"kind": "perception",
                                                 "mapping": dataclasses.asdict(LIFT)}, 0)
    info = calibrate(src, toy_data, tmp_path / "cal", trajectories=1, holdout=1,
                     pos_weights=(1e-3,), quiet=True)
    assert info["fits"][0]["holdout_miou"] < info["holdout_miou_before"]
    assert info["bias"] == "start" and info["holdout_miou"] == info["holdout_miou_before"]
    new = load_perception(tmp_path / "cal")[0]
    for a, b in zip(jax.tree.leaves(params), jax.tree.leaves(new)):
        np.testing.assert_array_equal(np.asarray(b), np.asarray(a))


def test_calibrate_refuses_a_checkpoint_without_lift(toy_data, tmp_path):
    src = tmp_path / "src"                    # the meta alone decides: no parameter is read
    src.mkdir()
    (src / "meta.json").write_text(json.dumps({"kind": "perception",
                                               "mapping": dataclasses.asdict(MappingConfig.tiny())}))
    with pytest.raises(UserError, match="lift"):
        calibrate(src, toy_data, tmp_path / "cal", trajectories=1, holdout=1, quiet=True)
    assert not (tmp_path / "cal").exists()

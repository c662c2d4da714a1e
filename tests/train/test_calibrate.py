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
from escape_jax.train.calibrate import calibrate, fit_readout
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


def test_calibrate_changes_only_the_readout_and_records_itself(toy_data, tmp_path):
    params = mapping.init_params(0, LIFT)
    meta = {"kind": "perception", "mapping": dataclasses.asdict(LIFT),
            "step": 3}
    src = save_params(tmp_path / "src", params, meta, 3)
    info = calibrate(src, toy_data, tmp_path / "cal", trajectories=1, holdout=1,
                     pos_weights=(1.0, 4.0), quiet=True)
    assert info["rows"] > 0 and all(f["loss_after"] < f["loss_before"] for f in info["fits"])
    assert info["holdout_miou"] == max(f["holdout_miou"] for f in info["fits"])
    new, _, new_meta = load_perception(tmp_path / "cal")
    assert new_meta["calibration"]["pos_weight"] == info["pos_weight"]
    assert read_meta(tmp_path / "cal")["step"] == 3
    for (path, a), b in zip(jax.tree_util.tree_flatten_with_path(params)[0], jax.tree.leaves(new)):
        name = jax.tree_util.keystr(path)
        changed = not np.array_equal(np.asarray(a), np.asarray(b))
        assert changed == (name in ("['params']['lift_readout']['bias']",
                                    "['params']['lift_readout']['gain']")), name


def test_calibrate_refuses_a_checkpoint_without_lift(toy_data, tmp_path):
    src = tmp_path / "src"                    # the meta alone decides: no parameter is read
    src.mkdir()
    (src / "meta.json").write_text(json.dumps({"kind": "perception",
                                               "mapping": dataclasses.asdict(MappingConfig.tiny())}))
    with pytest.raises(UserError, match="lift"):
        calibrate(src, toy_data, tmp_path / "cal", trajectories=1, holdout=1, quiet=True)
    assert not (tmp_path / "cal").exists()

"""Switches copied onto an export (`python -m escape_jax.train.export --switch`): the
parameters stay bit for bit, the meta records the switch, and a switch that would change the
parameters is refused."""

import dataclasses

import jax
import numpy as np
import pytest

from escape_jax import mapping
from escape_jax.model.config import MappingConfig
from escape_jax.train.checkpoint import CheckpointError, read_meta, save_params
from escape_jax.train.export import main, switch
from escape_jax.eval.run_perception import load_perception

LIFT = MappingConfig.tiny(depth_bins=8, class_embed=True, lift=True)


@pytest.fixture(scope="module")
def src(tmp_path_factory):
    params = mapping.init_params(0, LIFT)
    meta = {"kind": "perception", "mapping": dataclasses.asdict(LIFT), "name": "tiny lift"}
    return save_params(tmp_path_factory.mktemp("export") / "src", params, meta, 7), params


def test_a_read_switch_keeps_every_parameter_and_is_recorded(src, tmp_path):
    folder, params = src
    out = switch(folder, tmp_path / "out", {"lift_heights": 6, "lift_winner": True}, "tiny h6")
    new, mcfg, meta = load_perception(out)
    assert (mcfg.lift_heights, mcfg.lift_winner) == (6, True)
    assert meta["name"] == "tiny h6" and read_meta(out)["step"] == 7
    assert meta["switches"] == [{"from": "tiny lift", "set": {"lift_heights": 6,
                                                              "lift_winner": True}}]
    for a, b in zip(jax.tree.leaves(params), jax.tree.leaves(new)):
        np.testing.assert_array_equal(np.asarray(b), np.asarray(a))


def test_a_switch_that_changes_the_parameters_is_refused(src, tmp_path, capsys):
    folder, _ = src
    with pytest.raises(CheckpointError, match="would change the parameters"):
        switch(folder, tmp_path / "out", {"fine_masks": True})
    assert not (tmp_path / "out").exists()
    with pytest.raises(SystemExit, match="unknown config key 'lift_height'"):
        main(["--switch", str(folder), "--out", str(tmp_path / "out"),
              "--map-set", "lift_height=6"])
    with pytest.raises(SystemExit):
        main(["--switch", str(folder), "--out", str(tmp_path / "out")])   # no --map-set
    assert "at least one --map-set" in capsys.readouterr().err


def test_the_image_side_comes_from_the_donor_and_the_rest_stays(src, tmp_path):
    """`--image-side`: backbone, pixel and depth heads and the class vectors are the donor's
    (another initialisation), every other parameter the source's; a donor whose 2D side is
    configured otherwise is refused."""
    folder, params = src
    theirs = mapping.init_params(1, LIFT)
    donor = save_params(tmp_path / "donor", theirs, {"kind": "perception", "name": "donor",
                                                    "mapping": dataclasses.asdict(LIFT)}, 3)
    assert main(["--switch", str(folder), "--image-side", str(donor),
                 "--out", str(tmp_path / "out")]) == 0
    new, _, meta = load_perception(tmp_path / "out")
    assert meta["switches"][-1] == {"from": "tiny lift", "set": {}, "image_side": "donor"}
    p, q, d = params["params"], new["params"], theirs["params"]
    for key in ("backbone", "pixel_head", "depth_head"):
        for a, b in zip(jax.tree.leaves(d[key]), jax.tree.leaves(q[key])):
            np.testing.assert_array_equal(np.asarray(b), np.asarray(a))
    np.testing.assert_array_equal(np.asarray(q["grounder"]["class_embed"]),
                                  np.asarray(d["grounder"]["class_embed"]))
    for key in ("encoder", "map_head", "lift_readout", "queries"):
        for a, b in zip(jax.tree.leaves(p[key]), jax.tree.leaves(q[key])):
            np.testing.assert_array_equal(np.asarray(b), np.asarray(a))
    np.testing.assert_array_equal(np.asarray(q["grounder"]["mlp1"]["kernel"]),
                                  np.asarray(p["grounder"]["mlp1"]["kernel"]))
    other = dataclasses.replace(LIFT, depth_max=LIFT.depth_max + 1)
    odd = save_params(tmp_path / "odd", theirs, {"kind": "perception",
                                                  "mapping": dataclasses.asdict(other)}, 3)
    with pytest.raises(CheckpointError, match="differs in depth_max"):
        switch(folder, tmp_path / "out2", {}, image_side=odd)
    assert not (tmp_path / "out2").exists()
    # the donor is matched against the switched configuration: a 2D side trained at another
    # input size goes into a memory switched to that size, and not into one left as it was
    big = dataclasses.replace(LIFT, image_size=2 * LIFT.image_size)
    at = save_params(tmp_path / "at", theirs, {"kind": "perception",
                                                "mapping": dataclasses.asdict(big)}, 3)
    with pytest.raises(CheckpointError, match="differs in image_size"):
        switch(folder, tmp_path / "out3", {}, image_side=at)
    _, mcfg, _ = load_perception(switch(folder, tmp_path / "out3",
                                        {"image_size": big.image_size}, image_side=at))
    assert mcfg.image_size == big.image_size

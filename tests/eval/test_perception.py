"""Perception metrics on the toy trajectories with tiny untrained models: the pipeline runs,
its figures are fractions, and monitor scores follow their definitions."""

import numpy as np
import pytest

from escape_jax import mapping
from escape_jax.eval.perception import evaluate_perception, monitor_scores
from escape_jax.model.config import MappingConfig


@pytest.fixture(scope="module")
def data(toy_data):
    return toy_data


def test_monitor_scores_hand_example():
    pred = np.array([[1, 1, 0, 0], [0, 1, 0, 1]], bool)
    label = np.array([[1, 0, 0, 0], [0, 1, 1, 0]], bool)
    s = monitor_scores(pred, label)
    assert s["precision"] == pytest.approx(2 / 4) and s["recall"] == pytest.approx(2 / 3)
    assert s["f1"] == pytest.approx(2 * 0.5 * (2 / 3) / (0.5 + 2 / 3)) and s["positives"] == 3
    assert monitor_scores(np.zeros(3, bool), np.zeros(3, bool))["f1"] == 0.0


def test_miou_sums_over_frames_then_averages_the_classes_that_occur():
    """Class 0: 1 of 2 cells right in one frame, 3 of 4 in another -> 4/6, not the mean of
    1/2 and 3/4; class 1 never occurs (union 0) and does not count; class 2: 2/8."""
    from escape_jax.eval.perception import _miou

    inter = np.array([1, 0, 0]) + np.array([3, 0, 2])
    union = np.array([2, 0, 0]) + np.array([4, 0, 8])
    assert _miou(inter, union) == pytest.approx((4 / 6 + 2 / 8) / 2)
    assert _miou(np.zeros(3), np.zeros(3)) == 0.0


def test_group_scores_average_each_group_and_sum_its_recall():
    """Small objects: Apple 1 of 2 labelled cells found (union 3), Mug 0 of 2 (union 2): mIoU
    (1/3 + 0) / 2, recall 1/4; Floor 3/4 and recall 3/3; no large class occurs."""
    from escape_jax import categories as cat
    from escape_jax.eval.perception import group_scores

    inter, union, label = (np.zeros(cat.NUM_CLASSES) for _ in range(3))
    apple, mug, floor = cat.CLASS_ID["Apple"], cat.CLASS_ID["Mug"], cat.FLOOR_CLASS
    inter[[apple, mug, floor]] = [1, 0, 3]
    union[[apple, mug, floor]] = [3, 2, 4]
    label[[apple, mug, floor]] = [2, 2, 3]
    g = group_scores(inter, union, label)
    assert g["map_miou_small"] == pytest.approx(1 / 6) and g["map_recall_small"] == 0.25
    assert g["map_miou_floor"] == 0.75 and g["map_recall_floor"] == 1.0
    assert g["map_miou_large"] == 0.0 and g["map_recall_large"] == 0.0
    assert set(cat.MAP_GROUPS["small"]).isdisjoint(cat.MAP_GROUPS["large"])
    assert sum(len(v) for v in cat.MAP_GROUPS.values()) == cat.NUM_CLASSES


def test_perception_and_monitor_evaluation_run(data):
    from escape_jax.eval.run_perception import monitor_eval
    from escape_jax.train.config import MonitorTrainConfig
    from escape_jax.records import TrajectoryDataset
    from escape_jax.train.monitor import compiled_monitor

    mcfg = MappingConfig.tiny()
    params = mapping.init_params(0, mcfg)
    res = evaluate_perception(params, mcfg, str(data), frames=4, quiet=True)
    assert res["n"] == 2 and 0.0 <= res["map_miou"] <= 1.0 and 0.0 <= res["image_miou"] <= 1.0
    assert 0.0 <= res["map_recall_small"] <= 1.0 and 0.0 <= res["map_recall_floor"] <= 1.0
    assert 0 <= res["map_false_classes"] <= res["map_classes"] <= 87
    cfg = MonitorTrainConfig.tiny()
    mon = compiled_monitor(cfg)[2](0).params
    sc = monitor_eval(mon, cfg, TrajectoryDataset(data), (params, mcfg), frames=6)
    assert sc["positives"] > 0 and 0.0 <= sc["precision"] <= 1.0 and 0.0 <= sc["recall"] <= 1.0


def test_controls_score_the_same_model_blind_or_shifted(data, capsys):
    """A shift of at most 0 cells is no control at all; black frames feed the model zeros;
    the report carries Floor IoU and names its control; unknown controls are refused."""
    mcfg = MappingConfig.tiny()
    params = mapping.init_params(0, mcfg)
    kw = dict(frames=4, quiet=True)
    plain = evaluate_perception(params, mcfg, str(data), **kw)
    same = evaluate_perception(params, mcfg, str(data), control="shift", shift_cells=0, **kw)
    assert {k: same[k] for k in ("map_miou", "image_miou", "floor_iou")} == \
        {k: plain[k] for k in ("map_miou", "image_miou", "floor_iou")}
    black = evaluate_perception(params, mcfg, str(data), control="black", **kw)
    moved = evaluate_perception(params, mcfg, str(data), control="black+shift", **kw)
    assert black["control"] == "black" and 0.0 <= moved["floor_iou"] <= 1.0
    assert black["image_miou"] != plain["image_miou"]            # the masks did see the frames
    with pytest.raises(ValueError, match="control"):
        evaluate_perception(params, mcfg, str(data), control="noise", **kw)


def test_eval_perception_cli_takes_a_control():
    from escape_jax import cli

    assert cli.build_parser().parse_args(["eval", "perception"]).control == "none"
    a = cli.build_parser().parse_args(["eval", "perception", "--control", "black"])
    assert a.control == "black"
    with pytest.raises(SystemExit):
        cli.build_parser().parse_args(["eval", "perception", "--control", "noise"])


def test_depth_scores_follow_their_definitions():
    """Pixels of true depth 0 do not count; AbsRel sums |pred - d| / d, delta1 counts the
    ratios under 1.25."""
    import jax.numpy as jnp

    from escape_jax.model.depth import depth_scores

    pred = jnp.array([[1.0, 2.0], [3.0, 4.0]])
    depth = jnp.array([[1.0, 1.0], [2.5, 0.0]])
    rel, close, n = np.asarray(depth_scores(pred, depth, jnp.bool_(True)))
    assert n == 3 and close == 2 and rel == pytest.approx(0.0 + 1.0 + 0.2)
    assert np.asarray(depth_scores(pred, depth, jnp.bool_(False)))[2] == 0


def _forced_depth(params, mcfg, b: int):
    """Params whose depth head puts all its mass on bin `b` everywhere."""
    import jax
    import jax.numpy as jnp

    net = jax.tree.map(lambda a: a, params)
    net["params"]["depth_head"]["conv2"] = {
        "kernel": jnp.zeros((1, 1, mcfg.embed_dim, mcfg.depth_bins)),
        "bias": 50.0 * jax.nn.one_hot(b, mcfg.depth_bins)}
    return net


@pytest.mark.parametrize("source", ["escape", "film"])
def test_depth_metrics_of_a_constant_depth_head(data, source):
    """A head that says "bin 2" everywhere scores exactly the AbsRel and delta1 of that bin's
    centre against the frames' true depth, through either source; the film source's map and
    masks are fractions; a model without a depth head reports no depth."""
    from escape_jax.model.depth import bin_centres
    from escape_jax.records import TrajectoryDataset, batched_renderer
    from escape_jax.config import SimConfig

    mcfg = MappingConfig.tiny(depth_bins=8, class_embed=True)
    params = _forced_depth(mapping.init_params(0, mcfg), mcfg, 2)
    frames = 4
    res = evaluate_perception(params, mcfg, str(data), frames=frames, quiet=True, source=source)
    c = float(bin_centres(mcfg)[2])
    ds = TrajectoryDataset(data)
    render = batched_renderer(SimConfig.default(resolution=mcfg.image_size))
    depths = []
    for i in range(len(ds)):
        rec = ds[i]
        w = ds.window_arrays([(rec, 0)], frames, mcfg.grid_size, render, maps=False)
        depths.append(w["depth"][0][: min(frames, rec.length + 1)].ravel())
    d = np.concatenate(depths)
    d = d[d > 0]
    assert res["depth_absrel"] == pytest.approx(np.mean(np.abs(c - d) / d), rel=1e-4)
    assert res["depth_delta1"] == pytest.approx(np.mean(np.maximum(c / d, d / c) < 1.25),
                                                abs=1e-6)
    assert 0.0 <= res["map_miou"] <= 1.0 and 0.0 <= res["image_miou"] <= 1.0
    assert res["source"] == source
    if source == "escape":          # the same shapes as the plain run above: no new compile
        plain = evaluate_perception(mapping.init_params(0, MappingConfig.tiny()),
                                    MappingConfig.tiny(), str(data), frames=4, quiet=True)
        assert plain["depth_absrel"] is None and plain["depth_delta1"] is None


def test_train_film_then_score_it(data, tmp_path, capsys):
    """`escape train film` trains the image objective with a depth head and exports it; `escape
    eval perception --perception film` scores that export's map, masks and depth."""
    import json

    from escape_jax import cli
    from escape_jax.train.checkpoint import read_meta

    run = tmp_path / "film"
    assert cli.main(["train", "film", "--preset", "tiny", "--data", str(data),
                     "--workdir", str(run)]) == 0
    meta = read_meta(run / "export")
    assert meta["train"]["objective"] == "image"
    assert meta["mapping"]["depth_bins"] == 16 and meta["mapping"]["class_embed"]
    capsys.readouterr()
    assert cli.main(["eval", "perception", "--perception", "film", "--perception-dir",
                     str(run / "export"), "--data", str(data), "--frames", "3", "--json"]) == 0
    lines = [json.loads(x) for x in capsys.readouterr().out.splitlines()]
    names = {x["name"] for x in lines}
    groups = {f"map_{m}_{g}" for m in ("miou", "recall")
              for g in ("small", "large", "fixtures", "floor", "other")}
    assert {"map_miou", "image_miou", "floor_iou", "depth_absrel", "depth_delta1",
            "map_classes", "map_false_classes"} | groups == names
    assert all(x["perception"] == "film" for x in lines)


def test_film_commands_refuse_what_cannot_work(capsys, tmp_path):
    import dataclasses

    from escape_jax import cli
    from escape_jax.train.checkpoint import save_params

    # a checkpoint without a depth head: the message says how to train one
    plain = MappingConfig.tiny(class_embed=True)
    bare = save_params(tmp_path / "nodepth", mapping.init_params(0, plain),
                       {"kind": "perception", "mapping": dataclasses.asdict(plain)}, 0)
    assert cli.main(["eval", "perception", "--perception", "film", "--perception-dir",
                     str(bare)]) == 2
    assert "escape train film" in capsys.readouterr().err
    for bad in (["--set", "objective=joint"], ["--map-set", "depth_bins=0"]):
        assert cli.main(["train", "film", "--data", "d", "--workdir", "w"] + bad) == 2
        err = capsys.readouterr().err
        assert "objective" in err or "depth" in err

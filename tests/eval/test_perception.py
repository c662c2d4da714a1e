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


def test_perception_and_monitor_evaluation_run(data):
    from escape_jax.eval.run_perception import monitor_eval
    from escape_jax.train.config import MonitorTrainConfig
    from escape_jax.records import TrajectoryDataset
    from escape_jax.train.monitor import compiled_monitor

    mcfg = MappingConfig.tiny()
    params = mapping.init_params(0, mcfg)
    res = evaluate_perception(params, mcfg, str(data), frames=4, quiet=True)
    assert res["n"] == 2 and 0.0 <= res["map_miou"] <= 1.0 and 0.0 <= res["image_miou"] <= 1.0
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

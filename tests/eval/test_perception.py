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

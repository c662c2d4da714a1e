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


def test_perception_and_monitor_evaluation_run(data):
    from escape_jax.eval.run_perception import monitor_eval
    from escape_jax.train.config import MonitorTrainConfig
    from escape_jax.train.dataset import TrajectoryDataset
    from escape_jax.train.monitor import compiled_monitor

    mcfg = MappingConfig.tiny()
    params = mapping.init_params(0, mcfg)
    res = evaluate_perception(params, mcfg, str(data), frames=4, quiet=True)
    assert res["n"] == 2 and 0.0 <= res["map_miou"] <= 1.0 and 0.0 <= res["image_miou"] <= 1.0
    assert res == evaluate_perception(params, mcfg, str(data), frames=4, quiet=True)
    cfg = MonitorTrainConfig.tiny()
    mon = compiled_monitor(cfg)[2](0).params
    sc = monitor_eval(mon, cfg, TrajectoryDataset(data), (params, mcfg), frames=6)
    assert sc["positives"] > 0 and 0.0 <= sc["precision"] <= 1.0 and 0.0 <= sc["recall"] <= 1.0

"""Which poses see an object: direction, distance and occluders."""

import numpy as np

from escape_jax.config import SimConfig
from escape_jax.sim.viewpoints import YAWS, pose_views

CFG = SimConfig.tiny(resolution=100)


def test_pose_views_distance_direction_and_occlusion():
    lo, hi = np.array([-0.1, 0.8, 0.9]), np.array([0.1, 0.9, 1.1])
    cells = np.array([[0.0, 0.0], [0.0, 3.0]])
    ok = pose_views(cells, lo, hi, CFG)
    assert ok[0, list(YAWS).index(0)].any() and not ok[0, list(YAWS).index(180)].any()
    assert not ok[1].any()                            # 2 m away: beyond 1.5 m
    wall = (np.array([[-1.0, 0.0, 0.5]]), np.array([[1.0, 2.5, 0.6]]))
    assert not pose_views(cells, lo, hi, CFG, occluders=wall)[0].any()
    aside = (np.array([[2.0, 0.0, 0.5]]), np.array([[3.0, 2.5, 0.6]]))
    assert pose_views(cells, lo, hi, CFG, occluders=aside)[0].any()

"""Training windows without a cell-identity shortcut: quarter turns are exact rigid motions of
the grid and the camera together, shifts are whole cells, black frames keep the rest."""

import jax.numpy as jnp
import numpy as np
import pytest

from escape_jax.model.config import MappingConfig
from escape_jax.model.esm import cell_projection
from escape_jax.train.augment import (black_frames, grid_pivot, origin_shifts, quarter_turns,
                                      turn_poses)


@pytest.mark.parametrize("grid", [16, 15])
@pytest.mark.parametrize("k", [1, 2, 3])
def test_turned_pose_sees_each_turned_cell_where_the_original_saw_it(grid, k):
    """np.rot90 moves cell A[a, b]'s content to B[G-1-b, a]; the turned camera must project
    the anchors of every turned cell exactly where the original camera projected them."""
    cfg = MappingConfig.tiny(grid_size=grid, map_extent=grid * 0.25)
    pose = np.array([0.5, -0.25, 30.0, 15.0], np.float32)
    turned = turn_poses(pose, k, grid_pivot(grid, cfg.cell))
    uv0, ok0 = (np.asarray(a).reshape(grid, grid, cfg.n_ref, -1)
                for a in cell_projection(cfg, jnp.asarray(pose), jnp.zeros(2)))
    uv1, ok1 = (np.asarray(a).reshape(grid, grid, cfg.n_ref, -1)
                for a in cell_projection(cfg, jnp.asarray(turned), jnp.zeros(2)))
    assert ok0.any()
    np.testing.assert_array_equal(np.rot90(ok0, k, axes=(0, 1)), ok1)
    seen = np.rot90(ok0, k, axes=(0, 1))[..., 0]
    np.testing.assert_allclose(np.rot90(uv0, k, axes=(0, 1))[seen], uv1[seen], atol=1e-4)


def test_quarter_turns_of_a_batch_and_four_turns_are_the_identity():
    rng = np.random.default_rng(0)
    w = {"pose": rng.normal(size=(2, 3, 4)).astype(np.float32) % 360,
         "map_label": rng.random((2, 3, 16, 16, 5)) > 0.5, "rgb": np.ones((2, 3, 8, 8, 3))}
    out = quarter_turns(w, np.array([1, 0]), 16, 0.25)
    np.testing.assert_array_equal(out["map_label"][0], np.rot90(w["map_label"][0], 1, axes=(1, 2)))
    np.testing.assert_array_equal(out["map_label"][1], w["map_label"][1])
    np.testing.assert_allclose(out["pose"][1], w["pose"][1])
    assert out["rgb"] is w["rgb"]
    back = turn_poses(w["pose"], 4, grid_pivot(16, 0.25))
    np.testing.assert_allclose(back, w["pose"], atol=1e-4)


def test_shifts_are_whole_cells_within_reach_and_black_frames_keep_the_rest():
    s = origin_shifts(np.random.default_rng(1), 64, 3, 0.25)
    cells = s / 0.25
    np.testing.assert_allclose(cells, np.round(cells))
    assert s.dtype == np.float32 and np.abs(cells).max() == 3 and len(np.unique(cells)) == 7
    w = {"rgb": np.full((1, 2, 4, 4, 3), 7, np.uint8), "pose": np.ones((1, 2, 4))}
    b = black_frames(w)
    assert not b["rgb"].any() and b["rgb"].dtype == np.uint8 and b["pose"] is w["pose"]

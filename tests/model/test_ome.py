"""OME: the fixed-capacity cell selection equals dense attention whenever it holds every
visible cell, and drops the farthest ones when it does not."""

import jax
import jax.numpy as jnp
import numpy as np

from escape_jax.model.config import MappingConfig
from escape_jax.model.esm import camera_distance, cell_projection
from escape_jax.model.ome import OME, select_cells

CFG = MappingConfig.tiny()


def test_selected_cells_match_dense_and_overflow_drops_farthest():
    pose = jnp.array([0.0, 0.0, 0.0, 30.0])
    uv, valid = cell_projection(CFG, pose, jnp.zeros(2))
    hit = valid.any(-1)
    dist = camera_distance(CFG, pose, jnp.zeros(2))
    n, c = CFG.num_cells, CFG.embed_dim
    keys = jax.random.split(jax.random.key(0), 4)
    query = jax.random.normal(keys[0], (n, c))
    levels = [jax.random.normal(k, (h, w, c)) for k, (h, w) in zip(keys[1:], CFG.feature_shapes())]
    ome = OME(CFG)
    params = ome.init(jax.random.key(1), query, levels, uv, hit)
    run = jax.jit(lambda sel: ome.apply(params, query, levels, uv, hit, sel))
    dense = run(None)
    visible = int(hit.sum())
    assert 0 < visible < n
    roomy = run(select_cells(hit, dist, visible + 5))
    np.testing.assert_allclose(roomy, dense, atol=1e-5)
    tight_sel = select_cells(hit, dist, visible - 3)
    tight = run(tight_sel)
    kept = np.zeros(n, bool)
    kept[np.asarray(tight_sel)] = True
    dropped = np.asarray(hit) & ~kept
    assert dropped.sum() == 3
    assert np.asarray(dist)[dropped].min() >= np.asarray(dist)[kept & np.asarray(hit)].max()
    bias = np.asarray(params["params"]["output_proj"]["bias"])
    np.testing.assert_allclose(np.asarray(tight)[dropped], np.broadcast_to(bias, (3, c)), atol=1e-6)
    np.testing.assert_allclose(np.asarray(tight)[kept], np.asarray(dense)[kept], atol=1e-5)

"""MRU: cell references in the sampler's (x, y) order, and at initialisation (zero offset and
attention kernels) an average of the two slots that the heads' inputs cannot steer yet."""

import jax
import jax.numpy as jnp
import numpy as np

from escape_jax.model.config import MappingConfig
from escape_jax.model.mru import MRU, grid_reference

CFG = MappingConfig.tiny()


def test_grid_reference_puts_iz_on_x_and_ix_on_y():
    np.testing.assert_allclose(np.asarray(grid_reference(2)),
                               [[0.25, 0.25], [0.75, 0.25], [0.25, 0.75], [0.75, 0.75]])


def test_initial_mru_averages_both_slots_whatever_the_position():
    n, c = CFG.num_cells, CFG.embed_dim
    k = jax.random.split(jax.random.key(0), 4)
    q, prev, pos = (jax.random.normal(kk, (n, c)) for kk in k[:3])
    mru = MRU(CFG)
    params = mru.init(k[3], q, prev, pos)
    run = jax.jit(lambda a, b, p: mru.apply(params, a, b, p))
    out = run(q, prev, pos)
    assert out.shape == (n, c)
    np.testing.assert_allclose(np.asarray(run(q, prev, 3 * pos)), np.asarray(out), atol=1e-5)
    np.testing.assert_allclose(np.asarray(run(prev, q, pos)), np.asarray(out), atol=1e-5)
    assert not np.allclose(np.asarray(run(q, q, pos)), np.asarray(out), atol=1e-3)  # memory read

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from escape_jax.model.config import MappingConfig
from escape_jax.model.grounding import pool_memory, soft_pool_memory


def test_hard_pooling_is_the_mean_over_predicted_cells():
    mem = jnp.arange(12.0).reshape(4, 3)
    logits = jnp.array([[1.0, -1.0], [2.0, -1.0], [-1.0, -1.0], [-3.0, -1.0]])
    feats, present = pool_memory(mem, logits, jnp.array([0, 1]))
    np.testing.assert_allclose(feats[0], mem[:2].mean(0))
    assert present.tolist() == [True, False]


def test_soft_pooling_follows_the_most_likely_cells_and_is_differentiable():
    mem = jax.random.normal(jax.random.key(0), (50, 8))
    logits = jnp.full((50, 3), -6.0).at[7, 0].set(6.0).at[20, 1].set(6.0)
    feats = soft_pool_memory(mem, logits, jnp.array([0, 1, 2]))
    np.testing.assert_allclose(feats[0], mem[7], atol=1e-3)     # one confident cell dominates
    np.testing.assert_allclose(feats[1], mem[20], atol=1e-3)
    np.testing.assert_allclose(feats[2], mem.mean(0), atol=1e-5)  # no evidence: the mean
    g = jax.grad(lambda lg: soft_pool_memory(mem, lg, jnp.array([2]))[0, 0])(logits)
    assert float(jnp.abs(g[:, 2]).sum()) > 0 and float(jnp.abs(g[:, :2]).sum()) == 0


def test_unknown_pooling_is_refused():
    with pytest.raises(ValueError, match="pooling"):
        MappingConfig.tiny(pooling="max")


def test_class_embed_separates_classes_with_equal_memory():
    from escape_jax.model.grounding import Grounding

    cfg = MappingConfig.tiny(pooling="soft", class_embed=True)
    g = Grounding(cfg)
    mem = jnp.ones((10, cfg.embed_dim))
    logits = jnp.zeros((10, cfg.num_classes))                  # no evidence for any class
    feat2d = jax.random.normal(jax.random.key(1), (4, 4, cfg.mask_dim))
    ids = jnp.array([3, 5])
    params = g.init(jax.random.key(0), mem, logits, feat2d, ids)
    assert params["params"]["class_embed"].shape == (cfg.num_classes, cfg.mask_dim)
    apart = g.apply(params, mem, logits, feat2d, ids)
    assert float(jnp.abs(apart[0] - apart[1]).max()) > 0
    plain = Grounding(MappingConfig.tiny(pooling="soft"))
    same = plain.apply(plain.init(jax.random.key(0), mem, logits, feat2d, ids),
                       mem, logits, feat2d, ids)
    np.testing.assert_array_equal(same[0], same[1])            # memory alone cannot tell them apart

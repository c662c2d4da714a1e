"""Output heads: the map head's rare-positive prior, torch-style bilinear upsampling, and the
pixel head's top-down sum."""

import math

import jax
import jax.numpy as jnp
import numpy as np

from escape_jax.model.config import MappingConfig
from escape_jax.model.heads import MapHead, PixelHead, upsample

CFG = MappingConfig.tiny()


def test_map_head_starts_at_a_one_percent_prior():
    head = MapHead(CFG)
    mem = jax.random.normal(jax.random.key(0), (5, CFG.embed_dim))
    params = head.init(jax.random.key(1), mem)
    bias = np.asarray(params["params"]["fc2"]["bias"])
    assert bias.shape == (CFG.num_classes,) and np.allclose(bias, -math.log(99.0))
    assert np.allclose(1 / (1 + np.exp(-bias)), 0.01)
    assert head.apply(params, mem).shape == (5, CFG.num_classes)


def test_upsample_uses_half_pixel_centres():
    x = jnp.array([[0.0, 1.0]]).reshape(1, 2, 1)
    got = np.asarray(upsample(x, (1, 4)))[0, :, 0]
    np.testing.assert_allclose(got, [0.0, 0.25, 0.75, 1.0])    # torch align_corners=False


def test_pixel_head_sums_coarse_levels_into_the_finest():
    shapes = CFG.feature_shapes()
    keys = jax.random.split(jax.random.key(2), len(shapes))
    levels = [jax.random.normal(k, (1, h, w, CFG.embed_dim)) for k, (h, w) in zip(keys, shapes)]
    head = PixelHead(CFG)
    params = head.init(jax.random.key(3), levels)
    out = head.apply(params, levels)
    assert out.shape == (1, *shapes[0], CFG.mask_dim)
    coarse = levels[:-1] + [levels[-1] + 1.0]                   # the stride-32 level reaches it
    assert not np.allclose(np.asarray(head.apply(params, coarse)), np.asarray(out))

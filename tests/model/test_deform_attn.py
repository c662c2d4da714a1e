"""Multi-scale deformable attention against a plain NumPy bilinear (grid_sample contract)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from escape_jax.model.deform_attn import grid_offset_init, ms_deform_attn, ms_deform_attn_dense

SAMPLERS = [ms_deform_attn, ms_deform_attn_dense]


def numpy_msda(value, shapes, loc, attn):
    """Reference: bilinear, zero padding, align_corners=False, weighted sum over L x P."""
    b, s, m, dh = value.shape
    q = loc.shape[1]
    out = np.zeros((b, q, m, dh), np.float64)
    start = 0
    for lvl, (h, w) in enumerate(shapes):
        img = value[:, start:start + h * w].reshape(b, h, w, m, dh).astype(np.float64)
        start += h * w
        x = loc[:, :, :, lvl, :, 0].astype(np.float64) * w - 0.5     # b q m p
        y = loc[:, :, :, lvl, :, 1].astype(np.float64) * h - 0.5
        x0, y0 = np.floor(x), np.floor(y)
        for dy in (0, 1):
            for dx in (0, 1):
                xi, yi = x0 + dx, y0 + dy
                wgt = (1 - np.abs(x - xi)) * (1 - np.abs(y - yi))
                ok = (xi >= 0) & (xi < w) & (yi >= 0) & (yi < h)
                xc = np.clip(xi, 0, w - 1).astype(int)
                yc = np.clip(yi, 0, h - 1).astype(int)
                bi = np.arange(b)[:, None, None, None]
                mi = np.arange(m)[None, None, :, None]
                v = img[bi, yc, xc, mi]                                  # b q m p dh
                wt = np.where(ok, wgt, 0.0) * attn[:, :, :, lvl]
                out += np.sum(v * wt[..., None], axis=3)
    return out.reshape(b, q, m * dh)


def random_case(seed, b=2, q=7, m=2, dh=3, p=3, shapes=((4, 5), (2, 3), (1, 1))):
    rng = np.random.default_rng(seed)
    s = sum(h * w for h, w in shapes)
    value = rng.normal(size=(b, s, m, dh)).astype(np.float32)
    loc = rng.uniform(-0.3, 1.3, size=(b, q, m, len(shapes), p, 2)).astype(np.float32)
    loc[0, 0] = 1e6     # a behind-camera projection (huge after the division by eps)
    loc[0, 1] = -1e7
    loc[-1, 2, :, :, :, 0] = 1e30  # an extreme but finite coordinate
    attn = rng.uniform(size=(b, q, m, len(shapes) * p)).astype(np.float32)
    attn = (attn / attn.sum(-1, keepdims=True)).reshape(b, q, m, len(shapes), p)
    return value, shapes, loc, attn


@pytest.mark.parametrize("sample", SAMPLERS)
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_matches_numpy_reference(seed, sample):
    value, shapes, loc, attn = random_case(seed)
    got = np.asarray(sample(jnp.asarray(value), shapes, jnp.asarray(loc), jnp.asarray(attn)))
    want = numpy_msda(value, shapes, loc, attn)
    assert np.abs(got - want).max() < 1e-5
    assert np.abs(want).max() > 0.1                   # the case is not trivially zero
    assert np.all(got[0, :2] == 0.0)                  # far off-image samples contribute 0


@pytest.mark.parametrize("sample", SAMPLERS)
def test_reference_unit_checks(sample):
    """Scenic's checks: a 1x1 image of ones at (0,0), (.5,.5), (1,1) -> .25, 1, .25; a 1x10 row
    at x = .95, 1.0, 1.5 -> 1, .5, 0."""
    ones = jnp.ones((1, 1, 1, 1))
    locs = jnp.array([[0.0, 0.0], [0.5, 0.5], [1.0, 1.0]]).reshape(1, 3, 1, 1, 1, 2)
    out = sample(ones, ((1, 1),), locs, jnp.ones((1, 3, 1, 1, 1)))
    np.testing.assert_allclose(np.asarray(out).ravel(), [0.25, 1.0, 0.25], atol=1e-6)
    row = jnp.ones((1, 10, 1, 1))
    locs = jnp.array([[0.95, 0.5], [1.0, 0.5], [1.5, 0.5]]).reshape(1, 3, 1, 1, 1, 2)
    out = sample(row, ((1, 10),), locs, jnp.ones((1, 3, 1, 1, 1)))
    np.testing.assert_allclose(np.asarray(out).ravel(), [1.0, 0.5, 0.0], atol=1e-6)


@pytest.mark.parametrize("sample", SAMPLERS)
def test_gradients_match_finite_differences(sample):
    value, shapes, loc, attn = random_case(3, b=1, q=3)
    loc = np.clip(loc, -0.2, 1.2)
    args = [jnp.asarray(a, jnp.float32) for a in (value, loc, attn)]
    f = jax.jit(lambda v, l, a: jnp.sum(jnp.sin(sample(v, shapes, l, a))))
    grads = jax.jit(jax.grad(f, argnums=(0, 1, 2)))(*args)
    rng = np.random.default_rng(0)
    for i, g in enumerate(grads):
        assert np.all(np.isfinite(np.asarray(g)))
        d = rng.normal(size=args[i].shape).astype(np.float32) * 1e-2
        plus = list(args); plus[i] = args[i] + d
        minus = list(args); minus[i] = args[i] - d
        fd = (f(*plus) - f(*minus)) / 2.0
        assert abs(float(fd) - float(jnp.sum(g * d))) < 5e-3 * max(1.0, abs(float(fd)))


def test_dense_gradients_equal_gather_gradients():
    value, shapes, loc, attn = random_case(4)
    args = [jnp.asarray(a, jnp.float32) for a in (value, loc, attn)]
    grads = [jax.grad(lambda v, l, a, s=s: jnp.sum(jnp.sin(s(v, shapes, l, a))), (0, 1, 2))(*args)
             for s in SAMPLERS]
    for g, h in zip(*grads):
        assert np.abs(np.asarray(g) - np.asarray(h)).max() < 1e-4
        assert np.abs(np.asarray(g)).max() > 1e-3


@pytest.mark.parametrize("sample", SAMPLERS)
def test_bad_shapes_raise(sample):
    value, shapes, loc, attn = random_case(0)
    with pytest.raises(ValueError, match="spatial_shapes"):
        sample(jnp.asarray(value), shapes[:2], jnp.asarray(loc[:, :, :, :2]),
                       jnp.asarray(attn[:, :, :, :2]))
    with pytest.raises(ValueError, match="weights"):
        sample(jnp.asarray(value), shapes, jnp.asarray(loc), jnp.asarray(attn[..., :1]))


def test_grid_offset_init_ring():
    bias = grid_offset_init(4, 2, 3)(None, (4 * 2 * 3 * 2,)).reshape(4, 2, 3, 2)
    np.testing.assert_allclose(bias[0, 0, :, :], [[1, 0], [2, 0], [3, 0]], atol=1e-6)
    np.testing.assert_allclose(bias[1, 1, 0], [0, 1], atol=1e-6)     # 90 degrees
    np.testing.assert_allclose(bias[2, 0, 1], [-2, 0], atol=1e-6)

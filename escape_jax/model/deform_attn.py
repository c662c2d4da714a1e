"""Multi-scale deformable attention (Deformable-DETR's MSDA) as a pure, differentiable function.

The numerical contract is the reference one (bevformer.md section 6): sampling locations are
(x, y) normalised to [0, 1] over each level (0 = top-left corner, 1 = bottom-right corner),
bilinear interpolation with zero padding and align_corners=False (pixel coordinate
loc * W - 0.5), attention weights already softmaxed over levels x points, and the output
channels are head-major.

Implementation (measured on this 2-core CPU, Q=10k, 4 heads, Dh=16, 3 levels x 8 points):
gathering all L*P*4 corners at once and summing materialises a (Q, M, L*P*4, Dh) temporary
(276 MB, ~1 s); a dense interpolation-matrix matmul takes ~77 ms; the scan below, one point
per step with the 4 corners gathered and weighted in the same fused loop, ~46 ms and 15 MB.
Coordinates are clipped before the integer cast, so behind-camera points (huge after the
division by eps) are safe.

Training needs the backward pass too, and there the gather becomes an XLA scatter-add, which
costs 10-20x the forward on CPU. `ms_deform_attn_dense` gives the same numbers without
gathers: each query's interpolation weights over a level are an outer product of two "tent"
vectors (bilinear weights are max(0, 1 - |x - j|) per axis) multiplied into the value, so
forward and backward are einsums. For OME at 128 px (levels 16x16, 8x8, 4x4, 4000 queries)
forward + backward take 107 ms instead of 214 ms. For MRU's 100x100 memory the dense matrix
is too large, and a variant that samples within +-R cells by static shifts measured slower
than the gather (318 ms vs 131 ms at R = 3), so MRU keeps the gather.
"""

from __future__ import annotations

from typing import Sequence

import jax
import jax.numpy as jnp


def _check(value, spatial_shapes, locations, weights):
    if value.ndim != 4:
        raise ValueError(f"value must be [B, S, M, Dh], got shape {value.shape}")
    b, s, m, _ = value.shape
    total = sum(h * w for h, w in spatial_shapes)
    if total != s:
        raise ValueError(f"spatial_shapes {tuple(spatial_shapes)} cover {total} tokens but value "
                         f"has S={s}")
    nl = len(spatial_shapes)
    if locations.ndim != 6 or locations.shape[-1] != 2 or locations.shape[0] != b \
            or locations.shape[2] != m or locations.shape[3] != nl:
        raise ValueError(f"locations must be [B={b}, Q, M={m}, L={nl}, P, 2], got {locations.shape}")
    if weights.shape != locations.shape[:-1]:
        raise ValueError(f"weights must be {locations.shape[:-1]}, got {weights.shape}")


def _level_sum(acc, table, head_offset, start, h, w, loc, attn):
    """acc + the 4-corner bilinear samples of one level at one point, weighted by attn.

    table f32[B*M*S, Dh]; head_offset i32[B, 1, M]; loc f32[B, Q, M, 2]; attn f32[B, Q, M].
    """
    x = jnp.clip(loc[..., 0] * w - 0.5, -2.0, w + 1.0)
    y = jnp.clip(loc[..., 1] * h - 0.5, -2.0, h + 1.0)
    x0f, y0f = jnp.floor(x), jnp.floor(y)
    fx, fy = x - x0f, y - y0f
    x0, y0 = x0f.astype(jnp.int32), y0f.astype(jnp.int32)
    for dy, wy in ((0, 1.0 - fy), (1, fy)):
        for dx, wx in ((0, 1.0 - fx), (1, fx)):
            xi, yi = x0 + dx, y0 + dy
            ok = (xi >= 0) & (xi < w) & (yi >= 0) & (yi < h)
            flat = head_offset + start + jnp.clip(yi, 0, h - 1) * w + jnp.clip(xi, 0, w - 1)
            tap = table.at[flat].get(mode="promise_in_bounds")
            acc = acc + tap * jnp.where(ok, wx * wy * attn, 0.0)[..., None]
    return acc


def ms_deform_attn(value: jax.Array, spatial_shapes: Sequence[tuple[int, int]],
                   locations: jax.Array, weights: jax.Array) -> jax.Array:
    """Multi-scale deformable attention.

    value f32[B, S, M, Dh] (levels concatenated, each row-major (H_l, W_l));
    spatial_shapes static ((H_l, W_l), ...); locations f32[B, Q, M, L, P, 2] as (x, y) in
    [0, 1]; weights f32[B, Q, M, L, P] -> f32[B, Q, M*Dh].

    A `lax.scan` over the points of each level accumulates in place: per step every
    (query, head) gathers its 4 corners and adds them, so no (.., P, 4, Dh) temporary exists.
    """
    spatial_shapes = tuple((int(h), int(w)) for h, w in spatial_shapes)
    _check(value, spatial_shapes, locations, weights)
    b, s, m, dh = value.shape
    q = locations.shape[1]
    table = jnp.transpose(value, (0, 2, 1, 3)).reshape(b * m * s, dh)
    head_offset = ((jnp.arange(b)[:, None, None] * m + jnp.arange(m)[None, None, :]) * s
                   ).astype(jnp.int32)
    weights = weights.astype(value.dtype)
    acc = jnp.zeros((b, q, m, dh), value.dtype)
    start = 0
    for lvl, (h, w) in enumerate(spatial_shapes):
        def body(carry, xs, h=h, w=w, start=start):
            loc, attn = xs
            return _level_sum(carry, table, head_offset, start, h, w, loc, attn), None

        xs = (jnp.moveaxis(locations[:, :, :, lvl], 3, 0), jnp.moveaxis(weights[:, :, :, lvl], 3, 0))
        acc, _ = jax.lax.scan(body, acc, xs)
        start += h * w
    return acc.reshape(b, q, m * dh)


def _tent(coord, size: int):
    """f32[..., size]: bilinear weights of pixel coordinate `coord` on each of `size` pixels."""
    return jax.nn.relu(1.0 - jnp.abs(coord[..., None] - jnp.arange(size, dtype=coord.dtype)))


def ms_deform_attn_dense(value: jax.Array, spatial_shapes: Sequence[tuple[int, int]],
                         locations: jax.Array, weights: jax.Array) -> jax.Array:
    """`ms_deform_attn` through dense per-query interpolation matrices (same contract).

    Per level the weight of pixel (i, j) for query q is sum_p a_p tent_y(p)[i] tent_x(p)[j],
    an einsum of size Q*M*P*H*W; zero padding is implicit (outside pixels do not exist).
    Worth it when the levels are small: memory is Q*M*H*W per level.
    """
    spatial_shapes = tuple((int(h), int(w)) for h, w in spatial_shapes)
    _check(value, spatial_shapes, locations, weights)
    b, _, m, dh = value.shape
    q = locations.shape[1]
    weights = weights.astype(value.dtype)
    out = jnp.zeros((b, q, m, dh), value.dtype)
    start = 0
    for lvl, (h, w) in enumerate(spatial_shapes):
        loc = locations[:, :, :, lvl]
        x = jnp.clip(loc[..., 0] * w - 0.5, -2.0, w + 1.0)
        y = jnp.clip(loc[..., 1] * h - 0.5, -2.0, h + 1.0)
        mat = jnp.einsum("bqmp,bqmpi,bqmpj->bqmij", weights[:, :, :, lvl], _tent(y, h), _tent(x, w))
        v = value[:, start:start + h * w].reshape(b, h, w, m, dh)
        out = out + jnp.einsum("bqmij,bijmd->bqmd", mat, v)
        start += h * w
    return out.reshape(b, q, m * dh)


def sample_at(maps: jax.Array, uv: jax.Array, dense: bool = False) -> jax.Array:
    """f32[N, P, K]: a map f32[h, w, K] read bilinearly at points uv f32[N, P, 2] (normalised
    (u, v); zero off the image), as one head, one level and one point of weight 1."""
    h, w, k = maps.shape
    n, p = uv.shape[:2]
    sample = ms_deform_attn_dense if dense else ms_deform_attn
    return sample(maps.reshape(1, h * w, 1, k), ((h, w),), uv.reshape(1, n * p, 1, 1, 1, 2),
                  jnp.ones((1, n * p, 1, 1, 1), maps.dtype)).reshape(n, p, k)


def grid_offset_init(num_heads: int, num_levels: int, num_points: int):
    """Bias init of a sampling-offset layer shaped (M, L, P, 2), flattened (Deformable-DETR).

    Head k starts along direction 2*pi*k/M, scaled onto the unit square; point i sits at radius
    i + 1; the pattern repeats over levels. The kernel starts at zero, so initial samples are
    this fixed ring around every reference point.
    """
    def init(key, shape, dtype=jnp.float32):
        del key
        th = jnp.arange(num_heads, dtype=jnp.float32) * (2.0 * jnp.pi / num_heads)
        d = jnp.stack([jnp.cos(th), jnp.sin(th)], -1)
        d = d / jnp.max(jnp.abs(d), -1, keepdims=True)
        radius = jnp.arange(1, num_points + 1, dtype=jnp.float32)
        g = d[:, None, None, :] * radius[None, None, :, None]
        g = jnp.broadcast_to(g, (num_heads, num_levels, num_points, 2))
        if g.size != shape[-1]:
            raise ValueError(f"offset bias of size {shape[-1]} does not match "
                             f"{num_heads}x{num_levels}x{num_points}x2")
        return g.reshape(shape).astype(dtype)
    return init

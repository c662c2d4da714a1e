"""The depth cue (issue 22): depth bins, their training target, and OME's anchor weights.

Sampling a cell's pillar anchors says what lies along their rays, not how far along: every
cell on a ray reads the same pixel. BEVDepth's answer is a per-pixel distribution over depth
bins trained on true depth; at run time it is predicted from RGB alone. Here the simulator's
depth is the training target (`depth_target`: the share of each stride-8 feature pixel's
pixels in each bin, linear between bin centres), and with `depth_weighting` OME weights each
anchor's samples by the predicted share at the anchor's own depth (`anchor_weights`, as
Lift-Splat weights a pixel's feature by its depth probability), so a cell in front of or
behind the visible surface receives little.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from escape_jax import geometry
from escape_jax.model.config import MappingConfig
from escape_jax.model.deform_attn import sample_at


def bin_centres(cfg: MappingConfig) -> jax.Array:
    """f32[depth_bins]: centres of equal bins over (0, depth_max]."""
    return (jnp.arange(cfg.depth_bins, dtype=jnp.float32) + 0.5) * (cfg.depth_max / cfg.depth_bins)


def expected_depth(depth_logits, cfg: MappingConfig, size: int) -> jax.Array:
    """f32[size, size]: the expectation of the predicted bins (logits f32[h, w, bins]),
    upsampled bilinearly to a frame of `size` pixels: the point depth a depth-projection
    mapper lifts and the depth metrics score."""
    from escape_jax.model.heads import upsample

    d = jnp.sum(jax.nn.softmax(depth_logits, -1) * bin_centres(cfg), -1, keepdims=True)
    return upsample(d, (size, size))[..., 0]


def depth_scores(pred, depth, valid) -> jax.Array:
    """f32[3]: (sum of |pred - depth| / depth, count with max(pred/depth, depth/pred) < 1.25,
    count) over the pixels where `valid` and the true depth is positive; AbsRel and delta<1.25
    are the first two over the third, summed over frames first."""
    ok = valid & (depth > 0)
    d = jnp.where(ok, depth, 1.0)
    p = jnp.maximum(pred, 1e-6)
    rel = jnp.abs(p - d) / d
    close = jnp.maximum(p / d, d / p) < 1.25
    return jnp.stack([jnp.sum(jnp.where(ok, rel, 0.0)), jnp.sum(ok & close), jnp.sum(ok)]
                     ).astype(jnp.float32)


def soft_bins(depth, cfg: MappingConfig) -> jax.Array:
    """f32[..., depth_bins]: each depth split linearly between its two nearest bin centres
    (clamped to the first and last), so the weights sum to 1."""
    step = cfg.depth_max / cfg.depth_bins
    pos = jnp.clip(jnp.asarray(depth, jnp.float32) / step - 0.5, 0.0, cfg.depth_bins - 1.0)
    return jax.nn.relu(1.0 - jnp.abs(pos[..., None] - jnp.arange(cfg.depth_bins)))


def depth_target(depth, shape, cfg: MappingConfig) -> jax.Array:
    """f32[h, w, depth_bins]: the depth histogram of each feature pixel of a frame's true
    depth f32[S, S] (soft bins averaged over the pixel's block; each row sums to 1)."""
    h, w = shape
    f = -(-depth.shape[0] // h)                   # the feature stride (ceil, as the backbone)
    soft = soft_bins(jax.image.resize(depth, (h * f, w * f), "nearest"), cfg)
    return soft.reshape(h, f, w, f, cfg.depth_bins).mean((1, 3))


def depth_loss(logits, depth, cfg: MappingConfig) -> jax.Array:
    """Cross-entropy of predicted depth logits f32[h, w, bins] against `depth_target`."""
    target = depth_target(depth, logits.shape[:2], cfg)
    return -jnp.mean(jnp.sum(target * jax.nn.log_softmax(logits, -1), -1))


def anchor_evidence(depth_logits, uv, anchor_depth, cfg: MappingConfig,
                    with_inside: bool = False) -> jax.Array:
    """f32[N, D, 2]: for each cell's anchors, the predicted share of the pixel under the anchor
    (bilinear, zero off the image) that lies AT the anchor's depth (the anchor holds what
    the pixel shows) and the share NEARER (the anchor is hidden); the rest is farther (the
    anchor is free space). The three partition each bin (triangles of one bin's width).

    depth_logits f32[h, w, bins]; uv f32[N, D, 2] normalised; anchor_depth f32[N, D] metres
    along the optical axis (behind the camera an anchor is off the image: zero).
    `with_inside` appends a third channel: how much of the pixel is on the image (bilinear
    weight, 1 inside), so that inside - nearer is the share of the anchor not hidden."""
    at_pixel = sample_at(jax.nn.softmax(depth_logits, -1), uv, cfg.dense_sampling)
    step = cfg.depth_max / cfg.depth_bins
    gap = (anchor_depth[..., None] - bin_centres(cfg)) / step      # > 0: the bin is nearer
    at, nearer = jax.nn.relu(1.0 - jnp.abs(gap)), jnp.clip(gap, 0.0, 1.0)
    out = [jnp.sum(at_pixel * at, -1), jnp.sum(at_pixel * nearer, -1)]
    if with_inside:
        out.append(jnp.sum(at_pixel, -1) * (anchor_depth > 0))
    return jnp.stack(out, -1)


def anchor_weights(depth_logits, uv, anchor_depth, cfg: MappingConfig) -> jax.Array:
    """f32[N, D]: the share of each anchor's pixel at the anchor's depth (`anchor_evidence`)."""
    return anchor_evidence(depth_logits, uv, anchor_depth, cfg)[..., 0]


def point_evidence(depth_logits, uv, probe_depth, cfg: MappingConfig) -> jax.Array:
    """f32[N, P]: `lift_width`'s probe weights: 1 - |probe depth - d| / lift_width (at least
    0), d the expected depth of the probe's pixel (bilinear, renormalised at the border),
    zero off the image and behind the camera."""
    expect = jnp.sum(jax.nn.softmax(depth_logits, -1) * bin_centres(cfg), -1, keepdims=True)
    both = sample_at(jnp.concatenate([expect, jnp.ones_like(expect)], -1), uv,
                     cfg.dense_sampling)                          # N, P, 2 (depth, inside)
    inside = both[..., 1]
    d = both[..., 0] / jnp.maximum(inside, 1e-6)
    near = jax.nn.relu(1.0 - jnp.abs(probe_depth - d) / cfg.lift_width)
    return jnp.where((probe_depth > geometry.EPS) & (inside > 1e-6), inside * near, 0.0)

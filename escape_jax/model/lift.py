"""Lifted class evidence (`MappingConfig.lift`, issue 22): what the frame says lies in each cell.

Learned per-cell queries that sample the frame at their pillar anchors can fit a map without
looking (they memorise layouts; black frames fit as well as real ones). The cue they lack is
depth: every cell along a ray reads the same pixel. This path makes the frame's contribution
explicit and geometric, as FILM's back-projection does, but differentiably and backwards (from
cells to pixels, like OME): each cell's probes (its D pillar anchors and its floor point) read
the per-pixel class probabilities (the class vectors' masks, `Grounding.class_logits`) and the
predicted share of the pixel's depth AT the probe's depth (`depth.anchor_evidence`). A class is
evidenced in a cell as strongly as its best probe shows it there:

    e[n, c] = max_a  at[n, a] * sigmoid(class_logit[pixel(n, a), c])

With `lift_heights` the probes are a denser pillar of their own (OME's 4 anchors, 0.625 m
apart, step over a small object on a counter); with `lift_winner` a pixel's sigmoid counts
only for its likeliest class (FILM's argmax), so the noise of 87 independent sigmoids does
not pile up in the running maximum. On 6 dev_unseen trajectories, the best per-class cut of
E scores a mean IoU of 0.095 with neither, 0.184 with the winner alone and 0.206 with both
(20 heights; `benchmarks/lift_evidence.py`, 2026-12-24).

With `lift_splat` the read runs the other way, as FILM and Lift-Splat do: every pixel of the
resized class masks is put in the cell its expected depth places it in (`splat_evidence`,
the map label's own lifting), and a cell takes the most any of its pixels shows.

The memory keeps the running maximum E_t = max(E_{t-1}, e_t) (the map label is cumulative in
the same way; with `lift_mean`, the mean of e over the frames that saw the cell; with
`lift_share`, E_t times each class's share of the sum of e over frames, so that one frame's
misread pixel in a cell that other frames show as something else fades) and the map
head adds a per-class affine reading of E plus a zero-initialised class-mixing term (Floor
only where nothing else was seen). Black frames give the same class probabilities everywhere
and no depth contrast, so E then carries no layout: the control stays honest. Gradients of
the map loss reach the 2D class masks and the depth head through E.
"""

from __future__ import annotations

import flax.linen as nn
import jax
import jax.numpy as jnp

from escape_jax import geometry
from escape_jax.model.config import MappingConfig
from escape_jax.model.deform_attn import sample_at

LIFT_GAIN = 8.0      # the readout's initial per-class gain on the evidence


def cell_evidence(class_logits, at, probe_uv, cfg: MappingConfig) -> jax.Array:
    """f32[N, K]: `e` above. class_logits f32[h, w, K]; at f32[N, P] the share of each probe's
    pixel at the probe's depth (0 off the image); probe_uv f32[N, P, 2]."""
    prob = sample_at(pixel_evidence(class_logits, cfg), probe_uv, cfg.dense_sampling)  # N, P, K
    return jnp.max(at[..., None] * prob, axis=1)


def pixel_evidence(class_logits, cfg: MappingConfig) -> jax.Array:
    """f32[h, w, K]: what each pixel says of each class, its sigmoid; with `lift_winner` only
    for its likeliest class (and those within `lift_winner_margin` logits of it)."""
    prob = jax.nn.sigmoid(class_logits)
    if cfg.lift_winner:            # FILM's argmax: a pixel evidences only its likeliest class
        top = jnp.max(class_logits, -1, keepdims=True) - cfg.lift_winner_margin
        prob = prob * (class_logits >= top)
    return prob


def splat_evidence(prob, depth, pose, origin, cfg: MappingConfig) -> jax.Array:
    """f32[N, K] (`lift_splat`): each pixel's evidence prob f32[S, S, K] put in the cell its
    z-depth f32[S, S] places it in, from pose f32[4] (x, z, yaw, horizon) and the grid's
    origin, exactly as the map label lifts the true image (`sim.labels.update_map_at`); a
    cell takes the most any of its pixels shows, cells no pixel lands in nothing."""
    g, k = cfg.grid_size, prob.shape[-1]
    cells, ok = geometry.pixel_cells(depth, pose[:2], pose[2], pose[3], cfg.fov_deg,
                                     cfg.camera_height, g, cfg.cell, origin)
    return jnp.zeros((g * g, k), prob.dtype).at[cells.reshape(-1)].max(
        jnp.where(ok[..., None], prob, 0.0).reshape(-1, k))


def reachable(probe_uv, probe_depth, cfg: MappingConfig, margin: float) -> jax.Array:
    """bool[N]: cells with a probe whose evidence can be non-zero this frame: on the image
    (within `margin` of it in normalised (u, v), where a bilinear read still touches the
    border pixels) and within the depth the lift weights reach (the bins' triangles or
    `lift_width`'s). A superset of the cells `cell_evidence` gives anything."""
    step = cfg.depth_max / cfg.depth_bins
    reach = cfg.depth_max + max(step, cfg.lift_width)
    on = jnp.all((probe_uv > -margin) & (probe_uv < 1.0 + margin), -1)
    return jnp.any(on & (probe_depth > -step) & (probe_depth < reach), -1)


def lift_cells(probe_uv, probe_depth, dist, cfg: MappingConfig, margin: float):
    """i32[lift_slots]: the cells whose evidence is read this frame, reachable ones first,
    nearest first; None when the slots cover the grid. Every other cell's evidence is zero,
    so reading only these is exact while the reachable cells fit the slots (at most 1,000
    for any pose of the shipped camera: tests/model/test_lift.py); beyond, the farthest are
    dropped. The gather over 87 class channels was 2/3 of the cpu preset's step at 10,000
    cells (80 of 118 ms)."""
    n = probe_uv.shape[0]
    if not cfg.lift_slots or cfg.lift_slots >= n:
        return None
    near = jnp.zeros(n) if dist is None else -dist
    score = jnp.where(reachable(probe_uv, probe_depth, cfg, margin), near, -jnp.inf)
    return jax.lax.top_k(score, cfg.lift_slots)[1]


def evidence_channels(cfg: MappingConfig) -> int:
    """Channels of `Memory.evidence`: the 87 classes' running maximum; with `lift_mean` the
    running count of frames that saw the cell (the mean's denominator) last; with
    `lift_share` the 87 classes' running sums and the sum of each frame's strongest class."""
    k = cfg.num_classes
    return 2 * k + 1 if cfg.lift_share else k + (1 if cfg.lift_mean else 0)


def class_evidence(evidence, cfg: MappingConfig) -> jax.Array:
    """f32[..., 87]: what the readout reads of `Memory.evidence`: the class channels (without
    `lift_mean`'s count); with `lift_share`, the running maximum times the class's share of
    the cell's evidence (0 where it has none)."""
    k = cfg.num_classes
    if not cfg.lift_share:
        return evidence[..., :k]
    total = evidence[..., 2 * k:]
    share = evidence[..., k:2 * k] / jnp.maximum(total, 1e-6)
    return evidence[..., :k] * jnp.where(total > 1e-6, share, 0.0)


def accumulate(prev, now, seen, cfg: MappingConfig):
    """The memory's evidence after a frame: prev f32[N, evidence_channels]; now f32[N, 87]
    this frame's `e`; seen f32[N] how much the frame saw of each cell (`lift_mean` only)."""
    k = cfg.num_classes
    if cfg.lift_share:
        return jnp.concatenate([jnp.maximum(prev[:, :k], now), prev[:, k:2 * k] + now,
                                prev[:, 2 * k:] + jnp.max(now, -1, keepdims=True)], -1)
    if not cfg.lift_mean:
        return jnp.maximum(prev, now)
    count = prev[:, k] + seen
    mean = (prev[:, :k] * prev[:, k:] + now) / jnp.maximum(count, 1e-6)[:, None]
    return jnp.concatenate([jnp.where(count[:, None] > 1e-6, mean, 0.0), count[:, None]], -1)


class LiftReadout(nn.Module):
    """Map logits from the accumulated evidence E f32[N, K]: a_c * E_c + b_c plus a class-mixing
    Dense that starts at zero (a_c starts at `LIFT_GAIN`: full evidence alone reaches a clear
    positive logit against the map head's 1% prior)."""

    cfg: MappingConfig

    @nn.compact
    def __call__(self, evidence):
        k = self.cfg.num_classes
        evidence = class_evidence(evidence, self.cfg)
        gain = self.param("gain", nn.initializers.constant(LIFT_GAIN), (k,))
        bias = self.param("bias", nn.initializers.zeros, (k,))
        mix = nn.Dense(k, kernel_init=nn.initializers.zeros, use_bias=False, name="mix")
        return evidence * gain + bias + mix(evidence)


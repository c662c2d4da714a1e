"""Observation-to-Memory Encoding (OME): spatial cross-attention from the memory into a frame.

Each memory query owns a pillar of D anchor points; each anchor is projected into the frame
(geometry.project) and the query samples `ome_points` points per anchor per level around its
projection (BEVFormer's MSDeformableAttention3D: flat point p belongs to anchor p mod D). One
softmax covers all levels x points, so the paper's sum over reference points is built in.
With one camera the visible-query selection of BEVFormer becomes a dense attention multiplied
by the hit mask (a query with no anchor in view gets only output_proj's bias), which keeps
shapes static. With `cfg.ome_capacity < 1` the attention runs only for a fixed number of
cells chosen per frame (`select_cells`: the visible ones, nearest first) and is scattered
back; every other cell gets the bias, exactly as if it were out of view. This is BEVFormer's
visible-query rebatching with a static capacity instead of a data-dependent length.
`ome_ring` and `ome_anchor_prior` (off by default) rescale the sampling offsets and bias each
head towards one anchor height; they change no parameter, so a trained model can take them.
`ome_geometry` tells each query where its cell lies relative to the camera (an allocentric
cell's index says nothing about it), `depth_weighting` scales each anchor's points by the
predicted chance that the pixel's content lies at the anchor's depth (issue 22).
"""

from __future__ import annotations

import flax.linen as nn
import jax
import jax.numpy as jnp

from escape_jax.model.config import MappingConfig
from escape_jax.model.deform_attn import grid_offset_init, ms_deform_attn, ms_deform_attn_dense

XAVIER = nn.initializers.xavier_uniform()


def select_cells(hit, dist, slots: int):
    """i32[slots]: the cells OME attends for, visible ones first, nearest first.

    hit bool[N], dist f32[N] (distance from the camera). Where more than `slots` cells are
    visible the farthest are dropped.
    """
    if slots >= hit.shape[0]:
        return jnp.arange(hit.shape[0])
    score = jnp.where(hit, -dist, -jnp.inf)
    return jax.lax.top_k(score, slots)[1]


def anchor_prior(num_heads: int, n_ref: int, strength: float) -> jax.Array:
    """f32[M, D]: `strength` where anchor == head mod D, else 0 (added to attention logits)."""
    own = jnp.arange(n_ref)[None, :] == (jnp.arange(num_heads) % n_ref)[:, None]
    return strength * own.astype(jnp.float32)


class OME(nn.Module):
    cfg: MappingConfig

    @nn.compact
    def __call__(self, query, levels, ref_uv, hit, sel=None, deterministic: bool = True,
                 geo=None, anchor_w=None):
        """query f32[N, C]; levels [f32[H_l, W_l, C]] x L; ref_uv f32[N, D, 2] normalised (u, v);
        hit bool[N]; sel i32[K] cells to attend for (None = all); geo f32[N, F] the cells'
        camera-relative geometry, embedded and added to the query that places the samples and
        to the output (None: off); anchor_w f32[N, D] multiplies the attention of each anchor's
        points (None: off) -> f32[N, C] (the attended value, before the residual)."""
        cfg = self.cfg
        n_all, c = query.shape
        if sel is not None:
            query, ref_uv, hit = query[sel], ref_uv[sel], hit[sel]
            geo = None if geo is None else geo[sel]
            anchor_w = None if anchor_w is None else anchor_w[sel]
        geo_embed = None
        if geo is not None:
            geo_embed = nn.Dense(c, name="geo_fc2")(nn.relu(nn.Dense(c, name="geo_fc1")(geo)))
            query = query + geo_embed
        n = query.shape[0]
        m, nl, d, pz = cfg.num_heads, len(levels), cfg.n_ref, cfg.ome_points
        p = pz * d
        shapes = tuple(f.shape[:2] for f in levels)
        level_embed = self.param("level_embed", nn.initializers.normal(1.0), (nl, c))
        flat = jnp.concatenate([f.reshape(-1, c) + level_embed[i] for i, f in enumerate(levels)])
        value = nn.Dense(c, kernel_init=XAVIER, name="value_proj")(flat).reshape(-1, m, c // m)
        off = nn.Dense(m * nl * p * 2, kernel_init=nn.initializers.zeros,
                       bias_init=grid_offset_init(m, nl, p), name="sampling_offsets")(query)
        off = off.reshape(n, m, nl, pz, d, 2)
        norm = jnp.array([[w, h] for h, w in shapes], jnp.float32)      # L, 2 as (W, H)
        off = off * cfg.ome_ring
        loc = ref_uv[:, None, None, None, :, :] + off / norm[None, None, :, None, None, :]
        loc = loc.reshape(n, m, nl, p, 2)
        attn = nn.Dense(m * nl * p, kernel_init=nn.initializers.zeros, name="attention_weights")(query)
        attn = attn.reshape(n, m, nl, pz, d) + anchor_prior(m, d, cfg.ome_anchor_prior)[None, :, None, None]
        attn = jax.nn.softmax(attn.reshape(n, m, nl * p), -1).reshape(n, m, nl, p)
        if anchor_w is not None:                 # point p belongs to anchor p mod D
            attn = attn * jnp.tile(anchor_w, pz)[:, None, None, :]
        sample = ms_deform_attn_dense if cfg.dense_sampling else ms_deform_attn
        out = sample(value[None], shapes, loc[None], attn[None])[0]
        if geo_embed is not None:
            out = out + nn.Dense(c, name="geo_value")(geo_embed)
        out = out * hit[:, None].astype(out.dtype)
        proj = nn.Dense(c, kernel_init=XAVIER, name="output_proj")
        out = proj(out)
        if sel is not None:                      # unselected cells: output_proj of zero
            base = jnp.broadcast_to(proj(jnp.zeros((1, c), out.dtype)), (n_all, c))
            out = base.at[sel].set(out, unique_indices=True)
        return nn.Dropout(cfg.dropout)(out, deterministic=deterministic)

"""The memory encoder: L post-norm layers of MRU -> norm -> OME -> norm -> FFN -> norm.

This is BEVFormer's layer order (bevformer.md section 2) with LayerNorm eps 1e-5 as in torch.
The ablation switches drop a sub-block: `use_mru=False` removes MRU (the memory is then a
function of the current frame only), `use_ome=False` removes OME (nothing from the frame
enters the memory; the paper's "w/o OME").
"""

from __future__ import annotations

import flax.linen as nn
import jax
import jax.numpy as jnp

from escape_jax.model.config import MappingConfig
from escape_jax.model.mru import MRU
from escape_jax.model.ome import OME

LN_EPS = 1e-5


class FFN(nn.Module):
    cfg: MappingConfig

    @nn.compact
    def __call__(self, x, deterministic: bool = True):
        cfg = self.cfg
        y = nn.relu(nn.Dense(cfg.ffn_dim, name="fc1")(x))
        y = nn.Dropout(cfg.dropout)(y, deterministic=deterministic)
        y = nn.Dense(cfg.embed_dim, name="fc2")(y)
        return nn.Dropout(cfg.dropout)(y, deterministic=deterministic)


class EncoderLayer(nn.Module):
    cfg: MappingConfig

    @nn.compact
    def __call__(self, q, prev, pos, levels, ref_uv, hit, sel=None, deterministic: bool = True,
                 geo=None, anchor_w=None):
        cfg = self.cfg
        if cfg.use_mru:
            q = nn.LayerNorm(LN_EPS, name="norm1")(q + MRU(cfg, name="mru")(q, prev, pos, deterministic))
        if cfg.use_ome:
            q = nn.LayerNorm(LN_EPS, name="norm2")(
                q + OME(cfg, name="ome")(q, levels, ref_uv, hit, sel, deterministic, geo, anchor_w))
        return nn.LayerNorm(LN_EPS, name="norm3")(q + FFN(cfg, name="ffn")(q, deterministic))


class PositionEmbedding(nn.Module):
    """Learned row + column tables (mmdet's LearnedPositionalEncoding): pos[ix, iz] =
    concat(col[iz], row[ix]), flattened to [G*G, C]."""

    cfg: MappingConfig

    @nn.compact
    def __call__(self):
        g, half = self.cfg.grid_size, self.cfg.embed_dim // 2
        row = self.param("row", nn.initializers.uniform(1.0), (g, half))
        col = self.param("col", nn.initializers.uniform(1.0), (g, half))
        pos = jnp.concatenate([jnp.broadcast_to(col[None], (g, g, half)),
                               jnp.broadcast_to(row[:, None], (g, g, half))], -1)
        return pos.reshape(g * g, -1)


class Encoder(nn.Module):
    cfg: MappingConfig

    @nn.compact
    def __call__(self, q, prev, levels, ref_uv, hit, sel=None, deterministic: bool = True,
                 geo=None, anchor_w=None) -> jax.Array:
        """geo f32[N, F] camera-relative cell geometry (`ome_geometry`), anchor_w f32[N, D]
        depth weights of the anchors (`depth_weighting`); both reach OME only."""
        pos = PositionEmbedding(self.cfg, name="pos")()
        for i in range(self.cfg.num_layers):
            q = EncoderLayer(self.cfg, name=f"layer{i}")(q, prev, pos, levels, ref_uv, hit, sel,
                                                         deterministic, geo, anchor_w)
        return q

"""Memory Retrieval and Update (MRU): deformable temporal attention over {Q, M_{t-1}}.

BEVFormer's temporal self-attention adapted to an allocentric memory: the memory grid is
fixed to the world, so M_{t-1} needs no ego-motion warp and both slots share the same 2D
reference (the query's own cell). Offsets and weights come from concat(M_{t-1}, Q + pos);
each slot has its own softmax over points; the two slots are averaged. Unlike BEVFormer
(pitfall 5 of bevformer.md) the current slot is the running layer input, which is what the
paper's MRU(Q_p, {Q, M_{t-1}}) says.
"""

from __future__ import annotations

import flax.linen as nn
import jax
import jax.numpy as jnp

from escape_jax.model.config import MappingConfig
from escape_jax.model.deform_attn import grid_offset_init, ms_deform_attn

XAVIER = nn.initializers.xavier_uniform()


def grid_reference(grid: int) -> jax.Array:
    """f32[G*G, 2]: each cell's centre as a deformable-attention location (x, y) in [0, 1].

    The memory is indexed [ix, iz] and flattened row-major, so the sampler's rows are ix
    (its y) and its columns iz (its x).
    """
    c = (jnp.arange(grid, dtype=jnp.float32) + 0.5) / grid
    ix, iz = jnp.meshgrid(c, c, indexing="ij")
    return jnp.stack([iz, ix], -1).reshape(-1, 2)


class MRU(nn.Module):
    cfg: MappingConfig

    @nn.compact
    def __call__(self, query, prev, pos, deterministic: bool = True):
        """query, prev, pos f32[N, C] (N = G*G) -> f32[N, C] (before the residual)."""
        cfg = self.cfg
        n, c = query.shape
        g, m, p = cfg.grid_size, cfg.num_heads, cfg.mru_points
        proj = nn.Dense(c, kernel_init=XAVIER, name="value_proj")
        value = jnp.stack([proj(prev), proj(query)]).reshape(2, n, m, c // m)
        head_in = jnp.concatenate([prev, query + pos], -1)
        off = nn.Dense(2 * m * p * 2, kernel_init=nn.initializers.zeros,
                       bias_init=_two_slot(grid_offset_init(m, 1, p)), name="sampling_offsets")(head_in)
        off = jnp.moveaxis(off.reshape(n, 2, m, 1, p, 2), 1, 0)          # 2, N, M, 1, P, 2
        loc = grid_reference(g)[None, :, None, None, None, :] + off / g
        attn = nn.Dense(2 * m * p, kernel_init=nn.initializers.zeros, name="attention_weights")(head_in)
        attn = jax.nn.softmax(attn.reshape(n, 2, m, p), -1)
        attn = jnp.moveaxis(attn, 1, 0)[:, :, :, None, :]                 # 2, N, M, 1, P
        out = ms_deform_attn(value, ((g, g),), loc, attn).mean(0)
        out = nn.Dense(c, kernel_init=XAVIER, name="output_proj")(out)
        return nn.Dropout(cfg.dropout)(out, deterministic=deterministic)


def _two_slot(init):
    """The same grid init repeated for the previous-memory and current-query slots."""
    def both(key, shape, dtype=jnp.float32):
        half = init(key, (shape[0] // 2,), dtype)
        return jnp.concatenate([half, half])
    return both

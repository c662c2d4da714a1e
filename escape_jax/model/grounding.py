"""Memory-Driven Target Grounding: object queries from the memory, masks from 2D features.

For class c, F_c pools the memory features of the cells the predicted map assigns to c, and an
MLP turns F_c into the query Q_c; the mask logits are the scaled dot products of Q_c with the
2D object features. Two poolings (`MappingConfig.pooling`):

* "hard" (the paper): the mean over the cells with sigmoid > 0.5 (logit > 0); a learned
  "absent" vector stands in when no cell qualifies. While a young map predicts no object,
  every object query is that one vector, and the image loss cannot make masks class-specific.
* "soft": a softmax over all cells of class c's map logit, so F_c always comes from the cells
  most likely to hold c, and the image loss also trains the map head through the weights.

`class_embed` adds a learned vector per class to the memory-derived query: the class prior a
briefly trained model needs to tell its masks apart before its memory holds class-specific
features; the paper has no such term. `static_queries` replaces the
memory-derived query with one learned vector per class (the paper's "w/ SQ").
"""

from __future__ import annotations

import flax.linen as nn
import jax
import jax.numpy as jnp

from escape_jax.model.config import MappingConfig


def pool_memory(mem, map_logits, class_ids):
    """Mean memory feature over cells predicted to hold each class.

    mem f32[N, C]; map_logits f32[N, K_all]; class_ids i32[K] -> (f32[K, C], present bool[K]).
    """
    on = (map_logits[:, class_ids] > 0.0).astype(mem.dtype)         # N, K
    count = on.sum(0)
    feats = jnp.einsum("nk,nc->kc", on, mem) / jnp.maximum(count, 1.0)[:, None]
    return feats, count > 0


def soft_pool_memory(mem, map_logits, class_ids):
    """Softmax-over-cells pooling: mem f32[N, C]; map_logits f32[N, K_all] -> f32[K, C]."""
    w = jax.nn.softmax(map_logits[:, class_ids], axis=0)               # N, K
    return jnp.einsum("nk,nc->kc", w, mem)


def mask_logits(query, feat2d):
    """Scaled dot products f32[K, h, w] of queries f32[K, D] with 2D features f32[h, w, D]."""
    return jnp.einsum("kd,hwd->khw", query, feat2d) / jnp.sqrt(jnp.float32(query.shape[-1]))


class Grounding(nn.Module):
    cfg: MappingConfig

    def setup(self):
        cfg = self.cfg
        if cfg.static_queries:
            self.static_queries = self.param("static_queries", nn.initializers.normal(1.0),
                                             (cfg.num_classes, cfg.mask_dim))
        else:
            # the "absent" vector exists under both poolings so that their params match
            self.absent = self.param("absent", nn.initializers.normal(1.0), (cfg.embed_dim,))
            self.mlp1 = nn.Dense(cfg.embed_dim)
            self.mlp2 = nn.Dense(cfg.mask_dim)
        if cfg.class_embed and not cfg.static_queries:
            self.class_embed = self.param("class_embed", nn.initializers.normal(1.0),
                                          (cfg.num_classes, cfg.mask_dim))

    def __call__(self, mem, map_logits, feat2d, class_ids):
        """mem f32[N, C]; map_logits f32[N, 87]; feat2d f32[h, w, D]; class_ids i32[K]
        -> mask logits f32[K, h, w] at the 2D features' resolution."""
        cfg = self.cfg
        if cfg.static_queries:
            return mask_logits(self.static_queries[class_ids], feat2d)
        if cfg.pooling == "soft":
            feats = soft_pool_memory(mem, map_logits, class_ids)
        else:
            feats, present = pool_memory(mem, map_logits, class_ids)
            feats = jnp.where(present[:, None], feats, self.absent[None])
        query = self.mlp2(nn.relu(self.mlp1(feats)))
        if cfg.class_embed:
            query = query + self.class_embed[class_ids]
        return mask_logits(query, feat2d)

    def class_logits(self, feat2d):
        """f32[h, w, 87]: every class's mask logit from its class vector alone (the image
        objective's masks; `lift` reads them as per-pixel class evidence)."""
        return jnp.moveaxis(mask_logits(self.class_embed, feat2d), 0, -1)

"""Output heads: the 3D map segmentation head and the 2D object-feature head.

The map head turns each memory cell into 87 logits (multi-hot, trained with BCE); its output
bias starts at the logit of a 1% prior, as positives are rare (RetinaNet's initialisation), so
training does not spend its first steps pushing every logit down. The pixel
head maps backbone features to the 2D object features that grounding queries compare with:
a small FPN-style top-down sum of the three projected levels at stride 8, then conv-GN-ReLU-
conv; mask logits are formed at stride 8 and upsampled (dot product and bilinear upsampling
commute, so this equals upsampling the features first at a fraction of the cost).
"""

from __future__ import annotations

import math

import flax.linen as nn
import jax

from escape_jax.model.backbone import norm
from escape_jax.model.config import MappingConfig


class MapHead(nn.Module):
    cfg: MappingConfig

    @nn.compact
    def __call__(self, mem):
        """mem f32[N, C] -> logits f32[N, num_classes]."""
        y = nn.relu(nn.Dense(self.cfg.embed_dim, name="fc1")(mem))
        prior = nn.initializers.constant(-math.log(99.0))    # sigmoid(b) = 0.01
        return nn.Dense(self.cfg.num_classes, bias_init=prior, name="fc2")(y)


def upsample(x, shape):
    """Bilinear resize of [H, W, C] to spatial `shape` (half-pixel centres, like torch's
    align_corners=False)."""
    return jax.image.resize(x, tuple(shape) + x.shape[2:], "bilinear", antialias=False)


class PixelHead(nn.Module):
    cfg: MappingConfig

    @nn.compact
    def __call__(self, levels):
        """levels [f32[B, H_l, W_l, C]] (strides 8, 16, 32) -> f32[B, H_0, W_0, mask_dim]."""
        d = self.cfg.mask_dim
        top = levels[-1]
        for f in reversed(levels[:-1]):
            top = f + jax.vmap(upsample, in_axes=(0, None))(top, f.shape[1:3])
        y = nn.Conv(d, (3, 3), padding=((1, 1), (1, 1)), use_bias=False, name="conv1")(top)
        y = nn.relu(norm(d, "norm1")(y))
        return nn.Conv(d, (1, 1), name="conv2")(y)

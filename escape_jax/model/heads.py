"""Output heads: the 3D map segmentation head and the 2D object-feature head.

The map head turns each memory cell into 87 logits (multi-hot, trained with BCE); its output
bias starts at the logit of a 1% prior, as positives are rare (RetinaNet's initialisation), so
training does not spend its first steps pushing every logit down. The pixel
head maps backbone features to the 2D object features that grounding queries compare with:
a small FPN-style top-down sum of the three projected levels at stride 8 (at stride 4 with
`fine_masks`, which adds the stride-4 stage below them), then conv-GN-ReLU-conv; mask logits
are formed at that stride and upsampled (dot product and bilinear upsampling
commute, so this equals upsampling the features first at a fraction of the cost). The depth
head (`depth_bins > 0`) has the same form and predicts a distribution over depth bins.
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


def top_down(levels):
    """FPN-style sum of levels [f32[B, H_l, W_l, C]] (finest first) at the finest level."""
    top = levels[-1]
    for f in reversed(levels[:-1]):
        top = f + jax.vmap(upsample, in_axes=(0, None))(top, f.shape[1:3])
    return top


class ConvHead(nn.Module):
    """conv3x3-GN-ReLU-conv1x1 to `out` channels on the top-down sum of the levels."""

    hidden: int
    out: int

    @nn.compact
    def __call__(self, levels):
        """levels [f32[B, H_l, W_l, C]] (finest first) -> f32[B, H_0, W_0, out]."""
        y = nn.Conv(self.hidden, (3, 3), padding=((1, 1), (1, 1)), use_bias=False,
                    name="conv1")(top_down(levels))
        y = nn.relu(norm(self.hidden, "norm1")(y))
        return nn.Conv(self.out, (1, 1), name="conv2")(y)


def PixelHead(cfg: MappingConfig, name: str | None = None) -> ConvHead:
    """The 2D object features (mask_dim channels at the finest level's stride: 8, or 4 with
    `fine_masks`) that grounding queries score."""
    return ConvHead(cfg.mask_dim, cfg.mask_dim, name=name)


def DepthHead(cfg: MappingConfig, name: str | None = None) -> ConvHead:
    """Logits of the depth distribution (cfg.depth_bins) of each stride-8 feature pixel."""
    return ConvHead(cfg.embed_dim, cfg.depth_bins, name=name)

"""ResNet-18 / ResNet-50 feature extractors (flax linen) returning stride 8, 16, 32 maps
(and, on request, the stride-4 stage for finer 2D masks).

Normalisation is GroupNorm, not BatchNorm: batch statistics would couple the frames of a
scanned episode and the episodes of a batch, and need a mutable `batch_stats` collection
threaded through `lax.scan` and `vmap`. GroupNorm keeps `apply` a pure function of
(params, frame) and behaves the same in training and inference; no ImageNet BatchNorm
statistics exist here to preserve anyway (no pretrained weights can be downloaded).
Convolutions use explicit symmetric padding (torch's rule), so shapes are ceil(H / stride)
and a PyTorch copy with the same weights gives the same numbers.
"""

from __future__ import annotations

import math
from typing import Sequence

import flax.linen as nn
import jax
import jax.numpy as jnp


def groups_for(channels: int) -> int:
    """Up to 32 groups (the GroupNorm paper's default) of at least 4 channels each.

    One channel per group is degenerate on a 1x1 map (stride 32 of a 32 px input): the
    variance is 0 and rounding noise is amplified by 1/sqrt(eps).
    """
    return math.gcd(32, max(1, channels // 4))


def conv(features: int, k: int, stride: int = 1, name: str | None = None) -> nn.Conv:
    p = k // 2
    return nn.Conv(features, (k, k), (stride, stride), padding=((p, p), (p, p)),
                   use_bias=False, name=name)


def norm(channels: int, name: str | None = None) -> nn.GroupNorm:
    return nn.GroupNorm(num_groups=groups_for(channels), epsilon=1e-5, name=name)


class BasicBlock(nn.Module):
    """Two 3x3 convs (ResNet-18/34)."""

    features: int
    stride: int = 1
    expansion = 1

    @nn.compact
    def __call__(self, x):
        out_ch = self.features
        y = nn.relu(norm(out_ch, "norm1")(conv(out_ch, 3, self.stride, "conv1")(x)))
        y = norm(out_ch, "norm2")(conv(out_ch, 3, 1, "conv2")(y))
        if self.stride != 1 or x.shape[-1] != out_ch:
            x = norm(out_ch, "down_norm")(conv(out_ch, 1, self.stride, "down")(x))
        return nn.relu(x + y)


class Bottleneck(nn.Module):
    """1x1 -> 3x3 (strided) -> 1x1 x4 (ResNet-50, stride on the 3x3 as in torchvision)."""

    features: int
    stride: int = 1
    expansion = 4

    @nn.compact
    def __call__(self, x):
        mid, out_ch = self.features, self.features * 4
        y = nn.relu(norm(mid, "norm1")(conv(mid, 1, 1, "conv1")(x)))
        y = nn.relu(norm(mid, "norm2")(conv(mid, 3, self.stride, "conv2")(y)))
        y = norm(out_ch, "norm3")(conv(out_ch, 1, 1, "conv3")(y))
        if self.stride != 1 or x.shape[-1] != out_ch:
            x = norm(out_ch, "down_norm")(conv(out_ch, 1, self.stride, "down")(x))
        return nn.relu(x + y)


ARCHS = {"resnet18": (BasicBlock, (2, 2, 2, 2)), "resnet50": (Bottleneck, (3, 4, 6, 3))}


class ResNet(nn.Module):
    """Returns the stage 2, 3, 4 outputs (strides 8, 16, 32) of a [B, H, W, 3] batch (the
    batch axis is required: GroupNorm normalises everything but axis 0); with `stride4` the
    stage-1 output (stride 4) comes first."""

    arch: str = "resnet18"
    width: int = 64
    stride4: bool = False

    @nn.compact
    def __call__(self, x) -> Sequence[jax.Array]:
        block, depths = ARCHS[self.arch]
        x = nn.relu(norm(self.width, "stem_norm")(conv(self.width, 7, 2, "stem")(x)))
        x = nn.max_pool(x, (3, 3), (2, 2), padding=((1, 1), (1, 1)))
        feats = []
        for stage, depth in enumerate(depths):
            for i in range(depth):
                stride = 2 if (stage > 0 and i == 0) else 1
                x = block(self.width * 2 ** stage, stride, name=f"layer{stage + 1}_{i}")(x)
            if stage > 0 or self.stride4:
                feats.append(x)
        return feats


class Backbone(nn.Module):
    """ResNet + a 1x1 projection of each level to C channels with GroupNorm (BEVFormer's neck
    reduced to its lateral convs).

    Returns (fine, levels): levels the projected strides 8, 16, 32; fine the projected stride-4
    stage with `fine`, else None. Its GroupNorm scale starts at zero, so a head trained
    without it starts from the same features (the fine level adds nothing until trained).
    """

    arch: str
    width: int
    channels: int
    fine: bool = False

    @nn.compact
    def __call__(self, x):
        feats = ResNet(self.arch, self.width, self.fine, name="resnet")(x)
        fine = None
        if self.fine:
            y = nn.Conv(self.channels, (1, 1), use_bias=True, name="proj_fine")(feats[0])
            fine = nn.GroupNorm(num_groups=groups_for(self.channels), epsilon=1e-5,
                                scale_init=nn.initializers.zeros, name="proj_fine_norm")(y)
            feats = feats[1:]
        outs = []
        for lvl, f in enumerate(feats):
            y = nn.Conv(self.channels, (1, 1), use_bias=True, name=f"proj{lvl}")(f)
            outs.append(norm(self.channels, f"proj_norm{lvl}")(y))
        return fine, outs


def image_mean_std() -> tuple[jax.Array, jax.Array]:
    """ImageNet channel statistics used to normalise frames in [0, 1]."""
    return (jnp.array([0.485, 0.456, 0.406], jnp.float32),
            jnp.array([0.229, 0.224, 0.225], jnp.float32))

"""The reactive local monitor (paper section 3.3): is a target manipulable right here, now?

A ResNet over the current RGB frame and a small CNN over an egocentric crop of the semantic map
around the agent (rotated so the agent looks "up" the crop) feed one linear layer to 87
"manipulable now" logits. The policy preempts its plan when the target class fires.
"""

from __future__ import annotations

import flax.linen as nn
import jax
import jax.numpy as jnp

from escape_jax.model.backbone import ResNet, norm


def egocentric_crop(grid_map: jax.Array, agent_cell: jax.Array, yaw_deg, size: int) -> jax.Array:
    """f32[size, size, K]: the map around `agent_cell` (ix, iz), rows ahead of the agent first.

    Row r, column c of the crop is the cell `agent + forward * (size//2 - r) + right * (c -
    size//2)`; cells off the map read as zeros.
    """
    g = grid_map.shape[0]
    th = jnp.deg2rad(jnp.asarray(yaw_deg, jnp.float32))
    fwd = jnp.round(jnp.stack([jnp.sin(th), jnp.cos(th)])).astype(jnp.int32)     # (dx, dz)
    right = jnp.stack([fwd[1], -fwd[0]])
    h = size // 2
    r = jnp.arange(size)
    ahead = (h - r)[:, None, None] * fwd[None, None, :]
    side = (r - h)[None, :, None] * right[None, None, :]
    cells = agent_cell[None, None, :] + ahead + side                                # [S,S,2]
    ok = jnp.all((cells >= 0) & (cells < g), -1)
    vals = grid_map[jnp.clip(cells[..., 0], 0, g - 1), jnp.clip(cells[..., 1], 0, g - 1)]
    return jnp.where(ok[..., None], vals, 0.0)


class Monitor(nn.Module):
    width: int = 16
    arch: str = "resnet18"
    num_classes: int = 87

    @nn.compact
    def __call__(self, rgb: jax.Array, crop: jax.Array) -> jax.Array:
        """rgb f32[B, S, S, 3] normalised, crop f32[B, c, c, 87] map probabilities -> [B, 87]."""
        img = ResNet(self.arch, self.width, name="resnet")(rgb)[-1].mean((1, 2))
        m = crop
        for i, ch in enumerate((32, 64)):
            m = nn.Conv(ch, (3, 3), (2, 2), padding=((1, 1), (1, 1)), name=f"map_conv{i}")(m)
            m = nn.relu(norm(ch, f"map_norm{i}")(m))
        feats = jnp.concatenate([img, m.mean((1, 2))], -1)
        return nn.Dense(self.num_classes, name="classifier")(feats)

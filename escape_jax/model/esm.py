"""The Episodic Spatial Memory network: backbone, encoder, heads and grounding in one module.

`step` is one mapping step for ONE episode (batching is `vmap` outside): frame and camera
projection in, new memory features, map logits, 2D object features and the visibility of
every cell out. `ground` turns memory + map + 2D features into mask logits. `init_all` calls
both so that `init` creates every parameter of the configuration.
"""

from __future__ import annotations

import flax.linen as nn
import jax
import jax.numpy as jnp

from escape_jax import geometry
from escape_jax.model.backbone import Backbone, image_mean_std
from escape_jax.model.config import MappingConfig
from escape_jax.model.encoder import Encoder
from escape_jax.model.grounding import Grounding
from escape_jax.model.heads import MapHead, PixelHead
from escape_jax.model.ome import select_cells


def cell_projection(cfg: MappingConfig, pose, origin):
    """Pillar anchors of every cell projected into the frame taken at `pose`.

    pose f32[4] = world (x, z, yaw, horizon); origin f32[2] = world (x, z) of the grid centre.
    Returns (uv f32[N, D, 2] normalised, valid bool[N, D]).
    """
    proj = geometry.projection_matrix(pose[0], pose[1], pose[2], pose[3], cfg.image_size,
                                      cfg.fov_deg, cfg.camera_height)
    heights = geometry.pillar_heights(cfg.n_ref, cfg.pillar_lo, cfg.pillar_hi)
    pts = geometry.pillar_points(cfg.grid_size, cfg.cell, origin, heights)
    uv, valid = geometry.project(pts.reshape(-1, cfg.n_ref, 3), proj, cfg.image_size)
    return uv, valid


def camera_distance(cfg: MappingConfig, pose, origin):
    """f32[N]: horizontal distance from the camera to every cell centre."""
    xz = geometry.grid_centres(cfg.grid_size, cfg.cell, origin).reshape(-1, 2)
    return jnp.linalg.norm(xz - pose[:2], axis=-1)


def normalise_frame(rgb, size: int) -> jax.Array:
    """uint8 [0, 255] or float [0, 1] HxWx3 -> f32[size, size, 3], ImageNet-normalised."""
    x = rgb.astype(jnp.float32)
    if jnp.issubdtype(rgb.dtype, jnp.integer):
        x = x / 255.0
    if x.shape[:2] != (size, size):
        x = jax.image.resize(x, (size, size, 3), "bilinear")
    mean, std = image_mean_std()
    return (x - mean) / std


class EpisodicSpatialMemory(nn.Module):
    cfg: MappingConfig

    def setup(self):
        cfg = self.cfg
        self.queries = self.param("queries", nn.initializers.normal(1.0),
                                  (cfg.num_cells, cfg.embed_dim))
        self.backbone = Backbone(cfg.backbone, cfg.width, cfg.embed_dim)
        self.encoder = Encoder(cfg)
        self.map_head = MapHead(cfg)
        self.pixel_head = PixelHead(cfg)
        self.grounder = Grounding(cfg)

    def initial_memory(self):
        """f32[N, C]: M_{-1}, the learned memory queries (what MRU reads before any frame)."""
        return self.queries

    def step(self, x, uv, valid, prev, dist=None, deterministic: bool = True):
        """x f32[S, S, 3] normalised frame; uv, valid from `cell_projection`; prev f32[N, C];
        dist f32[N] from `camera_distance` (needed when cfg.ome_capacity < 1).

        Returns (memory f32[N, C], map_logits f32[N, K], feat2d f32[h, w, D], hit bool[N]).
        """
        # conv stacks get a batch axis of 1: flax GroupNorm treats axis 0 as the batch
        _, levels = self.backbone(x[None])
        feat2d = self.pixel_head(levels)[0]
        levels = [f[0] for f in levels]
        hit = jnp.any(valid, -1)
        sel = None
        if self.cfg.ome_slots < self.cfg.num_cells:
            sel = select_cells(hit, dist, self.cfg.ome_slots)
        mem = self.encoder(self.queries, prev, levels, uv, hit, sel, deterministic)
        return mem, self.map_head(mem), feat2d, hit

    def pixels(self, x):
        """f32[h, w, D]: the 2D object features of a normalised frame alone (no memory), for
        the image pretraining objective (`PerceptionTrainConfig.objective="image"`)."""
        _, levels = self.backbone(x[None])
        return self.pixel_head(levels)[0]

    def ground(self, mem, map_logits, feat2d, class_ids):
        return self.grounder(mem, map_logits, feat2d, class_ids)

    def init_all(self, x, uv, valid, prev, dist):
        mem, logits, feat2d, _ = self.step(x, uv, valid, prev, dist)
        return self.ground(mem, logits, feat2d, jnp.arange(self.cfg.num_classes))

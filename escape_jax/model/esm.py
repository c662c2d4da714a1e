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
from escape_jax.model.depth import anchor_evidence, expected_depth, point_evidence
from escape_jax.model.encoder import Encoder
from escape_jax.model.grounding import Grounding
from escape_jax.model.heads import DepthHead, MapHead, PixelHead, upsample
from escape_jax.model.lift import (LiftReadout, accumulate, cell_evidence, lift_cells,
                                   pixel_evidence, splat_evidence)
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


GEO_FEATURES = 4      # + 4 per anchor: see `cell_geometry`


def cell_geometry(cfg: MappingConfig, pose, origin):
    """Where every cell lies relative to the camera at `pose` (BEVFormer's ego-fixed queries
    know it from their index; an allocentric memory's must be told).

    Returns (features f32[N, 4 + 4 D]: forward and sideways offset and distance of the cell
    centre (metres / 2), log(1 + distance); per anchor its image (u, v) - 0.5 clipped to
    [-1.5, 1.5], in-view flag and depth / 2 clipped to [-2, 4]; probe_uv f32[N, D + 1, 2]
    and probe_depth f32[N, D + 1] (metres along the optical axis) of the D anchors and,
    last, the cell centre on the floor, where the depth evidence is read: the floor lies
    below every anchor).
    """
    uv, valid, depth = _probes(cfg, pose, origin, cfg.n_ref, 1)
    rel = geometry.grid_centres(cfg.grid_size, cfg.cell, origin).reshape(-1, 2) - pose[:2]
    yaw = jnp.deg2rad(pose[2])
    fwd = rel[:, 0] * jnp.sin(yaw) + rel[:, 1] * jnp.cos(yaw)
    side = rel[:, 0] * jnp.cos(yaw) - rel[:, 1] * jnp.sin(yaw)
    dist = jnp.linalg.norm(rel, axis=-1)
    cell = jnp.stack([fwd / 2, side / 2, dist / 2, jnp.log1p(dist)], -1)
    d = cfg.n_ref
    anchors = jnp.concatenate([jnp.clip(uv[:, :d] - 0.5, -1.5, 1.5),
                               valid[:, :d, None].astype(jnp.float32),
                               jnp.clip(depth[:, :d] / 2, -2.0, 4.0)[..., None]], -1)
    return jnp.concatenate([cell, anchors.reshape(anchors.shape[0], -1)], -1), uv, depth


def _probes(cfg: MappingConfig, pose, origin, n_heights: int, columns: int):
    """(uv f32[N, P, 2], valid bool[N, P], depth f32[N, P]) of every cell's probes at
    `n_heights` heights over the pillar span and, last, the floor point, on columns x columns
    pillars per cell at equal sub-cell offsets (the centre alone for 1): P = columns^2 (H + 1)."""
    proj = geometry.projection_matrix(pose[0], pose[1], pose[2], pose[3], cfg.image_size,
                                      cfg.fov_deg, cfg.camera_height)
    heights = jnp.concatenate([geometry.pillar_heights(n_heights, cfg.pillar_lo, cfg.pillar_hi),
                               jnp.zeros(1)])
    offs = ((jnp.arange(columns) + 0.5) / columns - 0.5) * cfg.cell
    origin = jnp.asarray(origin, jnp.float32)
    pts = jnp.concatenate([geometry.pillar_points(cfg.grid_size, cfg.cell,
                                                  origin + jnp.stack([dx, dz]), heights)
                           for dx in offs for dz in offs], axis=2)
    pts = pts.reshape(-1, columns * columns * (n_heights + 1), 3)
    uv, valid = geometry.project(pts, proj, cfg.image_size)
    return uv, valid, geometry.point_depth(pts, proj)


def lift_probes(cfg: MappingConfig, pose, origin):
    """(probe_uv, probe_depth): the lift's own probes, `lift_heights` (else OME's n_ref)
    heights and the floor point on `lift_columns`^2 pillars per cell (`_probes`)."""
    uv, _, depth = _probes(cfg, pose, origin, cfg.lift_heights or cfg.n_ref, cfg.lift_columns)
    return uv, depth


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
        rows = 1 if cfg.shared_query else cfg.num_cells
        self.queries = self.param("queries", nn.initializers.normal(1.0), (rows, cfg.embed_dim))
        self.backbone = Backbone(cfg.backbone, cfg.width, cfg.embed_dim, cfg.fine_masks)
        self.encoder = Encoder(cfg)
        self.map_head = MapHead(cfg)
        self.pixel_head = PixelHead(cfg)
        if cfg.depth_bins:
            self.depth_head = DepthHead(cfg)
        self.grounder = Grounding(cfg)
        if cfg.lift:
            self.lift_readout = LiftReadout(cfg)

    def initial_memory(self):
        """f32[N, C]: M_{-1}, the learned memory queries (what MRU reads before any frame);
        with `shared_query` one vector for every cell."""
        return jnp.broadcast_to(self.queries, (self.cfg.num_cells, self.cfg.embed_dim))

    def step(self, x, uv, valid, prev, dist=None, deterministic: bool = True, geo=None,
             probe_uv=None, probe_depth=None, prev_evidence=None, lift_probe=None,
             camera=None):
        """x f32[S, S, 3] normalised frame; uv, valid from `cell_projection`; prev f32[N, C];
        dist f32[N] from `camera_distance` (needed when cfg.ome_capacity < 1); geo, probe_uv
        and probe_depth from `cell_geometry` (needed with `ome_geometry` / `depth_weighting`
        / `depth_evidence` / `lift`; the evidence and the floor point's in-view flag join
        the geometry here); prev_evidence f32[N, E] the lifted evidence so far (`lift`; E from
        `lift.evidence_channels`); lift_probe from `lift_probes` (with `lift_heights` or
        `lift_columns`; None: the lift reads cell_geometry's probes); camera (pose f32[4],
        grid origin f32[2]) where `lift_splat` puts the pixels in their cells.

        Returns (memory f32[N, C], map_logits f32[N, K], feat2d f32[h, w, D], hit bool[N],
        depth logits f32[h, w, bins] or None without a depth head, evidence f32[N, E] or
        None without `lift`).
        """
        cfg = self.cfg
        feat2d, depth, levels = self._image(x)
        levels = [f[0] for f in levels]
        hit = jnp.any(valid, -1)
        sel = None
        if cfg.ome_slots < cfg.num_cells:
            sel = select_cells(hit, dist, cfg.ome_slots)
        anchor_w, evidence, shares = None, None, None
        if cfg.depth_weighting or cfg.depth_evidence:
            shares = anchor_evidence(depth, probe_uv, probe_depth, cfg,
                                     with_inside=cfg.lift_mean)       # N, D + 1, 2 (3)
            anchor_w = shares[:, :-1, 0] if cfg.depth_weighting else None
        if cfg.depth_evidence:
            floor_seen = (probe_depth[:, -1] > geometry.EPS) & jnp.all(
                (probe_uv[:, -1] > 0) & (probe_uv[:, -1] < 1), -1)
            geo = jnp.concatenate([geo, shares[..., :2].reshape(shares.shape[0], -1),
                                   floor_seen[:, None].astype(geo.dtype)], -1)
        if cfg.lift:
            if cfg.lift_splat:
                evidence = self._splat(feat2d, depth, camera, prev_evidence)
            elif lift_probe is None:
                evidence = self._lift(feat2d, depth, probe_uv, probe_depth, dist, shares,
                                      prev_evidence)
            else:
                evidence = self._lift(feat2d, depth, *lift_probe, dist, None, prev_evidence)
        mem = self.encoder(self.initial_memory(), prev, levels, uv, hit, sel, deterministic,
                           geo if cfg.ome_geometry else None, anchor_w)
        logits = self.map_head(mem)
        if cfg.lift:
            logits = logits + self.lift_readout(evidence)
        return mem, logits, feat2d, hit, depth, evidence

    def _lift(self, feat2d, depth, probe_uv, probe_depth, dist, shares, prev_evidence):
        """The memory's lifted evidence after this frame (model/lift.py), read for the cells
        `lift_cells` picks (the rest see nothing this frame)."""
        cfg = self.cfg
        n = probe_uv.shape[0]
        class_logits = self.grounder.class_logits(feat2d)
        margin = 0.5 / min(class_logits.shape[1], depth.shape[1])   # half a pixel
        cells = lift_cells(probe_uv, probe_depth, dist, cfg, margin)
        if cells is not None:
            probe_uv, probe_depth = probe_uv[cells], probe_depth[cells]
            shares = None if shares is None else shares[cells]
        if shares is None and (cfg.lift_mean or not cfg.lift_width):
            shares = anchor_evidence(depth, probe_uv, probe_depth, cfg,
                                     with_inside=cfg.lift_mean)
        at = (point_evidence(depth, probe_uv, probe_depth, cfg) if cfg.lift_width
              else shares[..., 0])
        now = cell_evidence(class_logits, at, probe_uv, cfg)
        seen = None
        if cfg.lift_mean:              # some probe in view and not hidden behind the surface
            seen = jnp.max(shares[..., 2] - shares[..., 1], -1)
        if cells is not None:
            now = jnp.zeros((n, now.shape[-1]), now.dtype).at[cells].set(now)
            seen = None if seen is None else jnp.zeros(n, seen.dtype).at[cells].set(seen)
        return accumulate(prev_evidence, now, seen, cfg)

    def _splat(self, feat2d, depth, camera, prev_evidence):
        """The evidence after this frame with `lift_splat`: the class masks and the expected
        depth resized to S x S pixels, each pixel put in its cell (model/lift.py)."""
        cfg, s = self.cfg, self.cfg.lift_splat
        logits = upsample(self.grounder.class_logits(feat2d), (s, s))
        now = splat_evidence(pixel_evidence(logits, cfg), expected_depth(depth, cfg, s),
                             *camera, cfg)
        return accumulate(prev_evidence, now, None, cfg)

    def pixels(self, x):
        """f32[h, w, D]: the 2D object features of a normalised frame alone (no memory), for
        the image pretraining objective (`PerceptionTrainConfig.objective="image"`)."""
        return self.pixels_and_depth(x)[0]

    def pixels_and_depth(self, x):
        """(`pixels`, depth logits f32[h, w, bins] or None without a depth head)."""
        return self._image(x)[:2]

    def _image(self, x):
        """The image side of a normalised frame: (2D object features f32[h, w, D], depth
        logits or None, the projected levels [f32[1, H_l, W_l, C]] OME samples)."""
        # conv stacks get a batch axis of 1: flax GroupNorm treats axis 0 as the batch
        fine, levels = self.backbone(x[None])
        feat2d = self.pixel_head(levels if fine is None else [fine, *levels])[0]
        depth = self.depth_head(levels)[0] if self.cfg.depth_bins else None
        return feat2d, depth, levels

    def ground(self, mem, map_logits, feat2d, class_ids):
        return self.grounder(mem, map_logits, feat2d, class_ids)

    def init_all(self, x, uv, valid, prev, dist, geo, probe_uv, probe_depth, prev_evidence):
        mem, logits, feat2d, *_ = self.step(x, uv, valid, prev, dist, True, geo, probe_uv,
                                            probe_depth, prev_evidence,
                                            camera=(jnp.zeros(4), jnp.zeros(2)))
        return self.ground(mem, logits, feat2d, jnp.arange(self.cfg.num_classes))

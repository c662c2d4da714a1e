"""The one pinhole camera: intrinsics, camera axes, pose -> projection, pillar points.

The renderer casts its rays along `camera_axes`, ALFRED's box fit and the viewpoint search
project with `camera_coords` / `to_pixels`, the memory and the put rule with
`projection_matrix` / `project`; the camera's height and field of view are `config`'s.

Conventions (shared with the simulator's renderer, see design.md):
  world   x right, y up, z forward (AI2-THOR). Heights here are metres above the FLOOR, so the
          floor's world y never enters: the camera sits `camera_height` above it.
  pose    (x, z, yaw, horizon): yaw in degrees, 0 faces +z, 90 faces +x; horizon in degrees,
          positive looks down.
  camera  x right, y down, z forward (the optical axis); square pinhole with `fov_deg` across.
  pixels  (u, v) with (0, 0) the top-left corner of the top-left pixel, u right, v down; the
          ray of pixel (i, j) (column i, row j) passes through (i + 0.5, j + 0.5). Normalised
          coordinates are (u / size, v / size) in [0, 1], the contract of deformable attention.
  grid    the memory is G x G cells of `cell` metres, indexed [ix, iz] along world x and z,
          centred on the episode's start: cell (G//2, G//2) has its centre on the start (x, z),
          so agent positions on the 0.25 m lattice fall on cell centres.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np

from escape_jax.config import CAMERA_HEIGHT, FOV_DEG

HI = jax.lax.Precision.HIGHEST  # projections stay exact f32 (no TF32), as BEVFormer insists
EPS = 1e-5                      # depth floor of the perspective division (BEVFormer's eps)


def focal_length(size: int, fov_deg: float = FOV_DEG) -> float:
    """Focal length in pixels of a square image `size` wide seeing `fov_deg` across."""
    return 0.5 * size / math.tan(math.radians(fov_deg) / 2.0)


def intrinsics(size: int, fov_deg: float = FOV_DEG) -> jax.Array:
    """f32[3,3] K of the square pinhole camera; principal point at the image centre."""
    f = focal_length(size, fov_deg)
    c = 0.5 * size
    return jnp.array([[f, 0.0, c], [0.0, f, c], [0.0, 0.0, 1.0]], jnp.float32)


def camera_axes(yaw_deg, horizon_deg, xp=jnp):
    """f32[..., 3, 3] rows = camera right, down, forward in world coordinates, for yaws and
    horizons that broadcast together; with `xp=numpy`, float64 numpy arrays (host code)."""
    dtype = jnp.float32 if xp is jnp else np.float64
    th = xp.deg2rad(xp.asarray(yaw_deg, dtype))
    h = xp.deg2rad(xp.asarray(horizon_deg, dtype))
    st, ct, sh, ch = xp.broadcast_arrays(xp.sin(th), xp.cos(th), xp.sin(h), xp.cos(h))
    zero = xp.zeros_like(st)
    right = xp.stack([ct, zero, -st], -1)
    forward = xp.stack([st * ch, -sh, ct * ch], -1)
    down = xp.stack([-st * sh, -ch, -ct * sh], -1)  # minus the camera's up vector
    return xp.stack([right, down, forward], -2)


def camera_coords(rel, axes, xp=jnp):
    """(x right, y down, z forward)[..., 3] of world vectors `rel` from the camera, with
    `axes` [..., 3, 3] from camera_axes broadcasting against rel's leading axes."""
    z = xp.sum(rel * axes[..., 2, :], -1)   # depth first: the box fit's gradients stay bit-identical
    x = xp.sum(rel * axes[..., 0, :], -1)
    y = xp.sum(rel * axes[..., 1, :], -1)
    return xp.stack([x, y, z], -1)


def to_pixels(cam, size: int, fov_deg: float = FOV_DEG, near: float | None = None, xp=jnp):
    """(u, v)[..., 2] in pixels (continuous, (0, 0) the top-left corner) of camera-frame
    points; with `near`, depths below it are raised to it first (a box fit's corners behind
    the camera)."""
    z = cam[..., 2] if near is None else xp.maximum(cam[..., 2], near)
    f = focal_length(size, fov_deg)
    return xp.stack([size / 2 + f * cam[..., 0] / z, size / 2 + f * cam[..., 1] / z], -1)


def world_to_camera(x, z, yaw_deg, horizon_deg, camera_height: float = CAMERA_HEIGHT) -> jax.Array:
    """f32[4,4] rigid transform from world (floor-relative heights) to the camera frame."""
    r = camera_axes(yaw_deg, horizon_deg)
    pos = jnp.stack([jnp.asarray(x, jnp.float32), jnp.float32(camera_height),
                     jnp.asarray(z, jnp.float32)])
    t = -jnp.matmul(r, pos, precision=HI)
    top = jnp.concatenate([r, t[:, None]], axis=1)
    return jnp.concatenate([top, jnp.array([[0.0, 0.0, 0.0, 1.0]], jnp.float32)], axis=0)


def projection_matrix(x, z, yaw_deg, horizon_deg, size: int, fov_deg: float = FOV_DEG,
                      camera_height: float = CAMERA_HEIGHT) -> jax.Array:
    """f32[3,4] P = K [R|t]: homogeneous world point -> (u*d, v*d, d) in pixels."""
    ext = world_to_camera(x, z, yaw_deg, horizon_deg, camera_height)[:3]
    return jnp.matmul(intrinsics(size, fov_deg), ext, precision=HI)


def project(points: jax.Array, proj: jax.Array, size: int):
    """Project world points f32[..., 3] with P f32[3,4].

    Returns (uv f32[..., 2] normalised to [0, 1] over the image, valid bool[...]). A point is
    valid when it is in front of the camera (depth > EPS) and strictly inside the image. Points
    behind the camera keep the sign of the division by max(depth, EPS) (huge but finite), as in
    BEVFormer; callers clip before indexing.
    """
    hom = jnp.concatenate([points, jnp.ones(points.shape[:-1] + (1,), points.dtype)], -1)
    cam = jnp.einsum("ij,...j->...i", proj, hom, precision=HI)
    depth = cam[..., 2]
    uv = cam[..., :2] / jnp.maximum(depth, EPS)[..., None] / size
    valid = (depth > EPS) & jnp.all((uv > 0.0) & (uv < 1.0), axis=-1)
    return uv, valid


def point_depth(points: jax.Array, proj: jax.Array) -> jax.Array:
    """f32[...]: depth along the optical axis (metres; negative behind the camera) of world
    points f32[..., 3] under P = K [R|t] (K's last row is (0, 0, 1))."""
    return jnp.einsum("j,...j->...", proj[2, :3], points, precision=HI) + proj[2, 3]


def grid_centres(grid: int, cell: float, origin) -> jax.Array:
    """f32[G, G, 2] world (x, z) of every cell centre, indexed [ix, iz]."""
    offs = (jnp.arange(grid, dtype=jnp.float32) - grid // 2) * cell
    origin = jnp.asarray(origin, jnp.float32)
    xs = origin[0] + offs
    zs = origin[1] + offs
    return jnp.stack(jnp.meshgrid(xs, zs, indexing="ij"), axis=-1)


def pillar_heights(n_ref: int, lo: float = 0.0, hi: float = 2.5) -> jax.Array:
    """f32[n_ref] anchor heights: centres of n_ref equal bins of [lo, hi] (BEVFormer's rule)."""
    return lo + (jnp.arange(n_ref, dtype=jnp.float32) + 0.5) / n_ref * (hi - lo)


def pillar_points(grid: int, cell: float, origin, heights: jax.Array) -> jax.Array:
    """f32[G, G, D, 3] world points (x, height, z) of every cell's pillar."""
    xz = grid_centres(grid, cell, origin)
    d = heights.shape[0]
    xz = jnp.broadcast_to(xz[:, :, None, :], (grid, grid, d, 2))
    y = jnp.broadcast_to(heights, (grid, grid, d))
    return jnp.stack([xz[..., 0], y, xz[..., 1]], axis=-1)


def pixel_points(depth: jax.Array, xz, yaw, horizon, fov_deg: float,
                 camera_height: float) -> jax.Array:
    """f32[S, S, 3] world points (x, height above floor, z) of every pixel of a square metric
    z-depth image f32[S, S] seen from (x, z) `xz` at `yaw` / `horizon` degrees."""
    size = depth.shape[0]
    f = focal_length(size, fov_deg)
    c = (jnp.arange(size, dtype=jnp.float32) + 0.5 - 0.5 * size) / f
    cu, cv = jnp.meshgrid(c, c, indexing="xy")                      # [S, S]: u along columns
    cam = jnp.stack([cu * depth, cv * depth, depth], -1)            # right, down, forward
    axes = camera_axes(yaw, horizon)                                # rows: right, down, forward
    xz = jnp.asarray(xz, jnp.float32)
    pos = jnp.stack([xz[0], jnp.float32(camera_height), xz[1]])
    return pos + jnp.einsum("hwk,kj->hwj", cam, axes)


def pixel_cells(depth: jax.Array, xz, yaw, horizon, fov_deg: float, camera_height: float,
                grid: int, cell: float, origin) -> tuple[jax.Array, jax.Array]:
    """(flat cell i32[S, S], on the grid bool[S, S]): the memory cell (ix * grid + iz, clipped)
    every pixel of a z-depth image lands in, as the map label lifts the frame."""
    pts = pixel_points(depth, xz, yaw, horizon, fov_deg, camera_height)
    idx = cell_index(pts[..., [0, 2]], grid, cell, origin)
    ok = jnp.all((idx >= 0) & (idx < grid), -1)
    return jnp.clip(idx[..., 0], 0, grid - 1) * grid + jnp.clip(idx[..., 1], 0, grid - 1), ok


def cell_index(xz, grid: int, cell: float, origin) -> jax.Array:
    """i32[..., 2]: the memory cell (ix, iz) containing world (x, z) (may lie off the grid)."""
    rel = (jnp.asarray(xz, jnp.float32) - jnp.asarray(origin, jnp.float32)) / cell
    return (jnp.round(rel) + grid // 2).astype(jnp.int32)

"""Which agent poses see an object, by geometry alone (host-side numpy).

Procedural generation uses it to reject layouts with unreachable objects, and the expert to
rank candidate poses before confirming the best ones with a render (geometry ignores
occlusion). Conventions are the simulator's: yaw 0 faces +z, 90 faces +x; horizon positive
looks down; the camera sits `cfg.camera_height` above the floor; an object is near enough when
the camera is within `cfg.visibility_distance` of its bounding box (actions.object_distance).
"""

from __future__ import annotations

import numpy as np

from escape_jax import geometry
from escape_jax.config import SimConfig

YAWS = np.array([0, 90, 180, 270])


def horizons(cfg: SimConfig) -> np.ndarray:
    return np.arange(cfg.horizon_min, cfg.horizon_max + 1, 15)


def sample_points(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """f32[K,3]: the box centre, five points of its top face, and two points (a quarter and
    three quarters up) on each vertical face; an object counts as in view when any is."""
    lo, hi = np.asarray(lo, np.float64), np.asarray(hi, np.float64)
    c = (lo + hi) / 2
    top = np.array([c[0], hi[1], c[2]])
    q = (hi - lo) / 4
    pts = [c, top] + [top + np.array([sx * q[0], 0.0, sz * q[2]])
                      for sx in (-1, 1) for sz in (-1, 1)]
    for axis in (0, 2):
        for side in (lo[axis], hi[axis]):
            for f in (0.25, 0.75):
                p = c.copy()
                p[axis] = side
                p[1] = lo[1] + f * (hi[1] - lo[1])
                pts.append(p)
    return np.stack(pts)


def unblocked(cam: np.ndarray, pts: np.ndarray, occ_lo: np.ndarray,
              occ_hi: np.ndarray) -> np.ndarray:
    """bool[N,K]: the segment from camera n to point k crosses none of the M occluder boxes
    (slab test; the last 2% of the segment is ignored so a point on a surface is not hidden by
    that surface)."""
    if len(occ_lo) == 0:
        return np.ones((len(cam), len(pts)), bool)
    d = pts[None, :, :] - cam[:, None, :]                                     # [N,K,3]
    inv = 1.0 / np.where(np.abs(d) < 1e-9, 1e-9, d)
    t1 = (occ_lo[None, None] - cam[:, None, None]) * inv[:, :, None]          # [N,K,M,3]
    t2 = (occ_hi[None, None] - cam[:, None, None]) * inv[:, :, None]
    tmin = np.minimum(t1, t2).max(-1)
    tmax = np.maximum(t1, t2).min(-1)
    hit = (tmax >= np.maximum(tmin, 0.0)) & (tmin <= 0.98)
    return ~hit.any(-1)


def pose_views(cells_xz: np.ndarray, lo, hi, cfg: SimConfig, *, floor_y: float = 0.0,
               points: np.ndarray | None = None, margin: float = 0.85,
               occluders: tuple[np.ndarray, np.ndarray] | None = None,
               near: np.ndarray | None = None) -> np.ndarray:
    """bool[N, 4, H]: from cell n at yaw YAWS[k] and horizon horizons(cfg)[h], one of the
    object's sample points projects inside the central `margin` of the image, in front of the
    camera, not behind one of the `occluders` boxes (lo[M,3], hi[M,3]), and the camera is
    within the visibility distance of the box [lo, hi] (or, when given, where `near[n]`: the
    simulator's own distance rule evaluated per cell)."""
    cells_xz = np.asarray(cells_xz, np.float64).reshape(-1, 2)
    lo, hi = np.asarray(lo, np.float64), np.asarray(hi, np.float64)
    out = np.zeros((len(cells_xz), len(YAWS), len(horizons(cfg))), bool)
    cam = np.stack([cells_xz[:, 0], np.full(len(cells_xz), floor_y + cfg.camera_height),
                    cells_xz[:, 1]], -1)                                       # [N,3]
    if near is None:
        near = np.linalg.norm(cam - np.clip(cam, lo, hi), axis=-1) <= cfg.visibility_distance
    near = np.asarray(near, bool)
    if not near.any():
        return out
    cam = cam[near]                     # only cells within reach are worth projecting
    pts = sample_points(lo, hi) if points is None else np.asarray(points, np.float64)
    axes = geometry.camera_axes(YAWS[:, None], horizons(cfg)[None, :], xp=np)  # [4,H,3,3]
    right, down, fwd = (np.ascontiguousarray(axes[..., k, :]) for k in range(3))
    d = pts[None, :, :] - cam[:, None, :]                                     # [n,K,3]
    z = np.einsum("nkc,yhc->nkyh", d, fwd)
    x = np.einsum("nkc,yhc->nkyh", d, right)
    y = np.einsum("nkc,yhc->nkyh", d, down)
    t = np.tan(np.deg2rad(cfg.fov_deg) / 2)
    zs = np.maximum(z, 1e-6)
    ok = (z > 0.05) & (np.abs(x / zs) <= margin * t) & (np.abs(y / zs) <= margin * t)
    if occluders is not None:
        olo = np.asarray(occluders[0], np.float64).reshape(-1, 3)
        ohi = np.asarray(occluders[1], np.float64).reshape(-1, 3)
        # only boxes that can lie between a camera and the object matter
        span_lo = np.minimum(cam.min(0), lo) - 1e-6
        span_hi = np.maximum(cam.max(0), hi) + 1e-6
        keep = np.all((olo <= span_hi) & (ohi >= span_lo), axis=1)
        free = unblocked(cam, pts, olo[keep], ohi[keep])
        ok &= free[:, :, None, None]
    out[near] = ok.any(axis=1)
    return out

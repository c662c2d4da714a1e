"""Pure-JAX renderer of the box world: RGB, instance ids, semantic classes and z-depth.

Camera (design.md): square pinhole with `cfg.fov_deg` across, focal f = (S/2) / tan(fov/2) px,
principal point (S/2, S/2); the ray of pixel (u, v) (column u, row v, (0, 0) top-left) passes
through (u + 0.5, v + 0.5). Camera frame x right, y down, z forward; yaw 0 faces world +z, 90
faces +x; positive horizon looks down. Ray directions have unit forward component, so the ray
parameter t *is* the z-depth along the optical axis (THOR's depth images).

Visibility rule, shared exactly by both renderers. Boxes not shown, and boxes containing the
camera (Unity culls back faces), are never seen. Otherwise a ray with slab interval
[t_near, t_far] hits the box when max(t_near, NEAR) <= t_far, at that entry depth, or at t_far
(the inside of the far wall) when it enters through the box's `hollow_face`. The nearest hit
wins, compared on a key whose upper bits are the depth's and whose low bits hold the box index
and the face code (axis, inside), so exact ties go to the lower box and every pixel has one
answer; the visible depth resolution is 2^-(20 - index bits) relative (2.4e-4, about 1 mm at
4 m, for 256 boxes).
Depth, normal and hit point are then recomputed exactly from the winning face's plane.

`render_reference` tests every box at every pixel (any yaw): the definition. `make_renderer` is
the fast path (yaw a multiple of 90, as every agent pose is) and gives the same keys, up to float
rounding at box edges. Why it is fast: in the yawed frame boxes stay axis-aligned and a ray's y/z
slab interval depends only on its image row, so it is computed once per (row, box); only boxes
meeting the view frustum are kept (`frame_chunk` at a time); each half-row then tests just the
boxes it can see (`row_chunk` slots at a time, a hollow box taking 3 slots: its side, far side and
back), each test a few multiplies and compares. Both chunk loops run until every candidate is
tested, so a crowded view is exact, only slower.
"""

from __future__ import annotations

import functools
import math
from typing import Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from escape_jax import geometry
from escape_jax.categories import OTHER_CLASS, type_tables
from escape_jax.config import SimConfig
from escape_jax.errors import UserError
from escape_jax.sim.state import NUM_TEXTURES, Camera, Primitives, WorldState, camera, primitives

NEAR = 1e-3          # metres: the near clip plane
_BIG = 1e30          # safe reciprocal of a zero direction component
_FOG = 0.035         # fog density per metre (mild)
_FOG_RGB = (0.62, 0.64, 0.68)
_CODE_BITS = 3       # face code in the key: 2 * axis + inside
DEFAULT_ROW_CHUNK = 8
DEFAULT_FRAME_CHUNK = 64


@struct.dataclass
class Frame:
    """One rendered view. `instance` is -1 and `semantic` Other where nothing is hit."""

    rgb: jax.Array        # u8[H,W,3]
    instance: jax.Array   # i32[H,W] object index
    semantic: jax.Array   # i32[H,W] class id in categories.CLASSES
    depth: jax.Array      # f32[H,W] metres along the optical axis, 0 where nothing is hit


# -- camera model (geometry's pinhole) ---------------------------------------------------------
def _pixel_offsets(cfg: SimConfig) -> np.ndarray:
    """Normalised image-plane coordinate of each pixel centre along a row (or a column)."""
    s = cfg.resolution
    f = geometry.focal_length(s, cfg.fov_deg)
    return ((np.arange(s, dtype=np.float64) + 0.5 - 0.5 * s) / f).astype(np.float32)


def _safe_inv(d):
    """1/d, with zero components mapped to a huge positive value (no inf, no 0*inf NaN)."""
    return jnp.where(d == 0, _BIG, 1.0 / jnp.where(d == 0, 1.0, d))


def _ray_dirs(cam: Camera, cfg: SimConfig):
    """World ray direction components (each f32[H,W]) with unit forward component."""
    off = jnp.asarray(_pixel_offsets(cfg))
    axes = geometry.camera_axes(cam.yaw, cam.horizon)
    xn, yn = off[None, :], off[:, None]
    return tuple(xn * axes[0, a] + yn * axes[1, a] + axes[2, a] for a in range(3))


# -- keys --------------------------------------------------------------------------------------
def _tag_bits(num_boxes: int) -> int:
    return _CODE_BITS + max(1, int(num_boxes - 1).bit_length())


def _pack(t, tag, bits: int):
    """f32 key ordering hits by (t, tag): t's bits with the low `bits` replaced by the tag."""
    raw = jax.lax.bitcast_convert_type(t, jnp.int32)
    key = (raw & jnp.int32(~((1 << bits) - 1))) | tag
    return jax.lax.bitcast_convert_type(key, jnp.float32)


def _visible_boxes(prims: Primitives, cam: Camera) -> jax.Array:
    """bool[P]: shown and not containing the camera."""
    inside = jnp.all((prims.lo <= cam.pos) & (cam.pos <= prims.hi), axis=-1)
    return prims.shown & ~inside


# -- shading (shared by both renderers) -------------------------------------------------------
def _hash2(i, j):
    """Deterministic lattice hash of integer-valued floats -> f32 in [0, 1)."""
    h = (i.astype(jnp.int32).astype(jnp.uint32) * jnp.uint32(73856093)
         ^ j.astype(jnp.int32).astype(jnp.uint32) * jnp.uint32(19349663))
    h = (h ^ (h >> 13)) * jnp.uint32(1274126177)
    h = h ^ (h >> 16)
    return (h >> 8).astype(jnp.float32) * (1.0 / (1 << 24))


def _tri(x):
    return jnp.abs(2.0 * (x - jnp.floor(x)) - 1.0)


def _pattern(tex, s, t):
    """Brightness factor in about [0.5, 1.1] of pattern `tex` at face coords (s, t) in cycles."""
    fs, ft = jnp.floor(s), jnp.floor(t)
    rs, rt = s - fs, t - ft
    pats = [
        0.94 + 0.12 * _hash2(jnp.floor(s * 4.0), jnp.floor(t * 4.0)),         # 0 plain, grainy
        jnp.where(rs < 0.5, 1.05, 0.72),                                       # 1 stripes
        jnp.where((fs + ft) * 0.5 == jnp.floor((fs + ft) * 0.5), 1.05, 0.7),   # 2 checks
        jnp.where((rs - 0.5) ** 2 + (rt - 0.5) ** 2 < 0.08, 0.6, 1.02),        # 3 dots
        0.65 + 0.45 * _hash2(fs, ft),                                          # 4 blocky noise
        0.8 + 0.25 * _tri(s + 0.35 * _tri(0.6 * t)),                           # 5 wood grain
        jnp.where(jnp.minimum(rs, rt) < 0.1, 0.55, 1.02),                      # 6 tiles
        jnp.where(_tri(0.5 * (s + t)) < 0.5, 1.05, 0.75),                      # 7 diagonal stripes
    ]
    assert len(pats) == NUM_TEXTURES
    out = pats[0]
    for k in range(1, NUM_TEXTURES):
        out = jnp.where(tex == k, pats[k], out)
    return out


def _box_tables(prims: Primitives, obj_type):
    """Flat per-box lookup tables for the per-pixel gathers of `_finish`."""
    class_of = jnp.asarray(type_tables()["class_of"])
    cls = class_of[obj_type[prims.obj]]
    rgb8 = jnp.round(jnp.clip(prims.color, 0.0, 1.0) * 255.0).astype(jnp.int32)
    meta = (prims.obj.astype(jnp.int32) << 11) | (cls << 4) | (prims.tex & 15)   # < 2^23
    color = (rgb8[:, 0] << 16) | (rgb8[:, 1] << 8) | rgb8[:, 2]
    return dict(planes=jnp.concatenate([prims.lo, prims.hi], -1).reshape(-1),  # side * 3 + axis
                lo=prims.lo.reshape(-1), meta=meta, color=color, scale=prims.tex_scale)


def _finish(prims: Primitives, obj_type, key, cam: Camera, cfg: SimConfig, light_dir, light_tint,
            ambient) -> Frame:
    """Frame from the per-pixel winning key: exact depth from the face plane, then shading."""
    packed, obj, sem, depth = _pixel_values(prims, obj_type, key, cam, cfg, light_dir,
                                            light_tint, ambient)
    # little-endian bytes of r | g << 8 | b << 16 are r, g, b, 0
    rgb = jax.lax.bitcast_convert_type(packed, jnp.uint8)[..., :3]
    return Frame(rgb=rgb, instance=obj, semantic=sem, depth=depth)


def _pixel_values(prims: Primitives, obj_type, key, cam: Camera, cfg: SimConfig, light_dir,
                  light_tint, ambient):
    """Per pixel: packed RGB word, instance, semantic and depth of the winning key's face."""
    bits = _tag_bits(prims.lo.shape[0])
    tab = _box_tables(prims, obj_type)
    hit = key < jnp.inf
    tag = jax.lax.bitcast_convert_type(key, jnp.int32) & jnp.int32((1 << bits) - 1)
    box = jnp.where(hit, tag >> _CODE_BITS, 0)
    axis, inside = (tag >> 1) & 3, (tag & 1) == 1
    axis = jnp.where(hit, jnp.minimum(axis, 2), 0)
    dx, dy, dz = _ray_dirs(cam, cfg)
    d_ax = jnp.where(axis == 0, dx, jnp.where(axis == 1, dy, dz))
    o_ax = jnp.where(axis == 0, cam.pos[0], jnp.where(axis == 1, cam.pos[1], cam.pos[2]))
    side = (d_ax < 0) ^ inside                      # which plane: lo (0) or hi (1)
    plane = tab["planes"][box * 6 + side * 3 + axis]
    t = (plane - o_ax) * _safe_inv(d_ax)
    depth = jnp.where(hit, t, 0.0)
    meta = tab["meta"][box]
    # texture coordinates: the two world axes across the face, from the box's min corner
    ua = jnp.where(axis == 0, 2, 0)
    va = jnp.where(axis == 1, 2, 1)
    pu = jnp.where(ua == 0, cam.pos[0] + depth * dx, cam.pos[2] + depth * dz)
    pv = jnp.where(va == 1, cam.pos[1] + depth * dy, cam.pos[2] + depth * dz)
    sc = tab["scale"][box]
    pat = _pattern(meta & 15, (pu - tab["lo"][box * 3 + ua]) * sc,
                   (pv - tab["lo"][box * 3 + va]) * sc)
    sign = jnp.where(d_ax < 0, 1.0, -1.0)           # the normal faces the camera
    lam = jnp.maximum(sign * jnp.where(axis == 0, light_dir[0],
                                       jnp.where(axis == 1, light_dir[1], light_dir[2])), 0.0)
    tilt = sign * jnp.where(axis == 0, 0.06, jnp.where(axis == 2, 0.04, 0.0))
    light = (ambient + (1.0 - ambient) * lam + tilt) * jnp.where(inside, 0.65, 1.0) * pat
    fog = 1.0 - jnp.exp(-_FOG * depth)
    col = tab["color"][box]
    packed = jnp.zeros_like(col)
    for c in range(3):
        base = ((col >> (16 - 8 * c)) & 255).astype(jnp.float32) * (1.0 / 255.0)
        v = (base * light * (1.0 - fog) + _FOG_RGB[c] * fog) * light_tint[c]
        v8 = jnp.round(jnp.clip(v, 0.0, 1.0) * 255.0).astype(jnp.int32)
        packed = packed | (v8 << (8 * c))
    obj = jnp.where(hit, meta >> 11, -1)
    sem = jnp.where(hit, (meta >> 4) & 127, OTHER_CLASS)
    return jnp.where(hit, packed, 0), obj, sem, depth


def _check(prims: Primitives, cfg: SimConfig) -> None:
    p = prims.lo.shape[-2] if prims.lo.ndim >= 2 else -1
    for name, arr, shape in (("lo", prims.lo, (p, 3)), ("hi", prims.hi, (p, 3)),
                             ("obj", prims.obj, (p,)), ("shown", prims.shown, (p,)),
                             ("hollow_face", prims.hollow_face, (p,)),
                             ("color", prims.color, (p, 3)), ("tex", prims.tex, (p,)),
                             ("tex_scale", prims.tex_scale, (p,))):
        if tuple(arr.shape) != shape:
            raise ValueError(f"Primitives.{name} has shape {tuple(arr.shape)}, expected {shape} "
                             "(render one view; vmap for batches)")
    if cfg.resolution < 1:
        raise UserError(f"resolution must be positive, got {cfg.resolution}")
    if cfg.max_objects > 1 << 12:
        raise ValueError(f"max_objects={cfg.max_objects} too large for the renderer's id packing")


# -- brute-force reference ----------------------------------------------------------------------
def render_reference(prims: Primitives, cam: Camera, light_dir, light_tint, ambient, obj_type,
                     cfg: SimConfig) -> Frame:
    """Every box against every pixel's ray (any yaw): the definition the fast path must match."""
    _check(prims, cfg)
    p = prims.lo.shape[0]
    bits = _tag_bits(p)
    d = jnp.stack(_ray_dirs(cam, cfg), -1)                                   # [H,W,3]
    inv = _safe_inv(d)
    vis = _visible_boxes(prims, cam)

    def step(best, b):
        t1, t2 = (prims.lo[b] - cam.pos) * inv, (prims.hi[b] - cam.pos) * inv
        near, far = jnp.minimum(t1, t2), jnp.maximum(t1, t2)
        tn, tf = jnp.max(near, -1), jnp.min(far, -1)
        ent, ext = jnp.argmax(near, -1), jnp.argmin(far, -1)
        d_ent = jnp.take_along_axis(d, ent[..., None], -1)[..., 0]
        hollow = (2 * ent + (d_ent < 0)) == prims.hollow_face[b]
        t_in = jnp.maximum(tn, NEAR)
        t = jnp.where(hollow, tf, t_in)
        code = jnp.where(hollow, 2 * ext + 1, 2 * ent)
        key = jnp.where(vis[b] & (t_in <= tf), _pack(t, (b << _CODE_BITS) | code, bits), jnp.inf)
        return jnp.minimum(best, key), None

    s = cfg.resolution
    best, _ = jax.lax.scan(step, jnp.full((s, s), jnp.inf, jnp.float32), jnp.arange(p))
    return _finish(prims, obj_type, best, cam, cfg, light_dir, light_tint, ambient)


# -- fast path ------------------------------------------------------------------------------
def _yaw_quadrant(yaw):
    """(cos, sin, odd) of the yaw snapped to a multiple of 90 degrees, exactly in {-1, 0, 1}."""
    k = jnp.round(yaw / 90.0).astype(jnp.int32) % 4
    c = jnp.asarray([1.0, 0.0, -1.0, 0.0], jnp.float32)[k]
    s = jnp.asarray([0.0, 1.0, 0.0, -1.0], jnp.float32)[k]
    return c, s, k % 2 == 1


def _to_yawed(prims: Primitives, cam: Camera):
    """Boxes relative to the camera in the yawed frame (x' right, y up, z' forward at horizon 0):
    still axis-aligned. Returns lo', hi' f32[P,3] and the hollow face renumbered in that frame."""
    c, s, _ = _yaw_quadrant(cam.yaw)
    lo, hi = prims.lo - cam.pos, prims.hi - cam.pos
    ax, bx = c * lo[:, 0] - s * lo[:, 2], c * hi[:, 0] - s * hi[:, 2]
    az, bz = s * lo[:, 0] + c * lo[:, 2], s * hi[:, 0] + c * hi[:, 2]
    lo_y = jnp.stack([jnp.minimum(ax, bx), lo[:, 1], jnp.minimum(az, bz)], -1)
    hi_y = jnp.stack([jnp.maximum(ax, bx), hi[:, 1], jnp.maximum(az, bz)], -1)
    f = jnp.maximum(prims.hollow_face, 0)
    axis, sign = f // 2, jnp.where(f % 2 == 1, 1.0, -1.0)
    nx, nz = jnp.where(axis == 0, sign, 0.0), jnp.where(axis == 2, sign, 0.0)
    nx2, nz2 = c * nx - s * nz, s * nx + c * nz
    face = jnp.where(axis == 1, f, jnp.where(jnp.abs(nx2) > 0.5, (nx2 > 0).astype(jnp.int32),
                                             4 + (nz2 > 0).astype(jnp.int32)))
    return lo_y, hi_y, jnp.where(prims.hollow_face >= 0, face, -1)


def _in_frustum(lo, hi, horizon, tan_half):
    """bool[P]: the yawed-frame box may meet the view frustum (conservative plane tests)."""
    h = jnp.deg2rad(horizon)
    fwd = jnp.stack([0.0, -jnp.sin(h), jnp.cos(h)])
    up = jnp.stack([0.0, jnp.cos(h), jnp.sin(h)])
    right = jnp.asarray([1.0, 0.0, 0.0])
    t = tan_half * 1.01 + 1e-3
    ok = jnp.ones(lo.shape[0], bool)
    for n in (fwd, t * fwd - right, t * fwd + right, t * fwd - up, t * fwd + up):
        pos = jnp.where(n > 0, hi, lo)              # the corner farthest along the normal
        ok = ok & (pos @ n >= -1e-4)
    return ok


def _cumsum(x):
    return jax.lax.associative_scan(jnp.add, x, axis=-1)


def _slot_owner(cs, j):
    """For slots laid out by counts with inclusive cumsum cs[..., N]: the entry owning each slot
    j[..., K] (the number of entries whose cumsum is <= j); N for slots past the end."""
    return jnp.sum((cs[..., None, :] <= j[..., :, None]).astype(jnp.int32), axis=-1)


class _View(NamedTuple):
    """What every pass of one fast render reads: the yawed boxes, the frustum's candidates and
    the per-row ray terms (y and z slab inverses, the faces they enter), with the static sizes."""

    lo: jax.Array            # f32[P,3] yawed-frame boxes
    hi: jax.Array
    hface: jax.Array         # i32[P] hollow face in the yawed frame, or -1
    fcs: jax.Array           # i32[P] inclusive cumsum of the frustum candidates
    xw: jax.Array            # world axis of x' (0 or 2); zw = 2 - xw
    idy: jax.Array           # f32[S,1] 1 / the rows' y direction
    idz: jax.Array
    yface: jax.Array         # i32[S,1] face a row's ray enters along y (2 or 3)
    zface: jax.Array
    p: int                   # boxes
    q_n: int                 # boxes per frame pass
    k_n: int                 # slots per row pass
    bits: int                # tag bits of a key
    s: int                   # resolution
    mid: int                 # columns [0, mid) look left (x' < 0)


def _box_rows(v: _View, c):
    """Frame pass c's boxes (the c-th q_n frustum candidates) against every row: their y/z
    slab interval [a1, f], entry and exit face codes, and the x'/t range each covers."""
    qb = _slot_owner(v.fcs, c * v.q_n + jnp.arange(v.q_n))                # [Q] box index
    qv = qb < v.p
    qb = jnp.minimum(qb, v.p - 1)
    ql, qh, qf = v.lo[qb], v.hi[qb], v.hface[qb]
    ty1, ty2 = ql[None, :, 1] * v.idy, qh[None, :, 1] * v.idy
    tz1, tz2 = ql[None, :, 2] * v.idz, qh[None, :, 2] * v.idz
    tyn, tzn = jnp.minimum(ty1, ty2), jnp.minimum(tz1, tz2)
    tyf, tzf = jnp.maximum(ty1, ty2), jnp.maximum(tz1, tz2)
    a, f = jnp.maximum(tyn, tzn), jnp.minimum(tyf, tzf)
    ent_y = tyn >= tzn
    zw = 2 - v.xw
    a1 = jnp.maximum(a, NEAR)
    tb = jnp.maximum(f, NEAR)
    lx, hx = ql[None, :, 0], qh[None, :, 0]
    xmin = jnp.where(lx < 0, lx / a1, lx / tb)
    xmax = jnp.where(hx > 0, hx / a1, hx / tb)
    return dict(ql=ql, qh=qh, qf=qf, a1=a1, f=f,
                hyz=jnp.where(ent_y, v.yface, v.zface) == qf[None, :],
                ent_code=jnp.where(ent_y, 2, 2 * zw),                      # entry axis * 2
                ext_code=jnp.where(tyf <= tzf, 3, 2 * zw + 1),             # exit axis * 2 + 1
                row_ok=qv[None, :] & (a1 <= f), xmin=xmin, xmax=xmax,
                margin=1e-4 * (1.0 + jnp.abs(xmin) + jnp.abs(xmax)),
                tag8=(qb << _CODE_BITS)[None, :])


def _half_slots(v: _View, rows: dict, side: int, x_range):
    """Per (row, box) slot counts of one image half (0 left, 1 right): a box its rows see
    takes one slot, a hollow one three (side, far side, back), laid out by cumsum `cs`."""
    x0, x1 = x_range[side]
    qf, ql, qh = rows["qf"], rows["ql"], rows["qh"]
    cand = rows["row_ok"] & (rows["xmax"] >= x0 - rows["margin"]) & (
        rows["xmin"] <= x1 + rows["margin"])
    hx_face = qf[None, :] == (1 if side == 0 else 0)      # hollow x face entered here
    mode_b = hx_face & ~rows["hyz"]
    hollow = rows["hyz"] | mode_b
    n = jnp.where(cand, jnp.where(hollow, 3, 1), 0)
    pn, pf = (qh[:, 0], ql[:, 0]) if side == 0 else (ql[:, 0], qh[:, 0])
    return dict(n=n, cs=_cumsum(n), hollow=hollow, mode_b=mode_b, pn=pn[None, :], pf=pf[None, :])


def _slot_params(v: _View, rows: dict, hv: dict, j):
    """Per (row, slot) thin-box parameters of slots j (i32[K]) of one half."""
    s, q_n = v.s, v.q_n
    valid = j[None, :] < hv["cs"][:, -1:]
    rows_q = (jnp.arange(s, dtype=jnp.int32) * q_n)[:, None]
    flat = jnp.minimum(_slot_owner(hv["cs"], j[None, :]), q_n - 1) + rows_q
    g = lambda x: jnp.broadcast_to(x, (s, q_n)).reshape(-1)[flat]  # noqa: E731
    sub = j[None, :] - g(hv["cs"] - hv["n"])
    a_, f_ = g(rows["a1"]), g(rows["f"])
    hol, mb = g(hv["hollow"]), g(hv["mode_b"])
    pn, pf = g(hv["pn"]), g(hv["pf"])
    ec, xc, tg = g(rows["ent_code"]), g(rows["ext_code"]), g(rows["tag8"])
    cxn = 2 * v.xw
    # sub-slot 0: solid box / side face (mode A) / entry face (mode B)
    s0 = ~hol | (sub == 0)
    A = jnp.where(s0, a_, jnp.where(sub == 1, a_, f_))
    F = jnp.where(s0 & mb, a_, f_)
    PN = jnp.where(s0 | (sub == 2), pn, pf)
    PF = jnp.where(s0 & hol & ~mb, pn, pf)
    code_x = jnp.where(~hol, cxn, jnp.where(s0, jnp.where(mb, ec, cxn),
                                            jnp.where(sub == 1, cxn + 1, xc)))
    code_yz = jnp.where(~hol, ec, code_x)
    A = jnp.where(valid, A, jnp.inf)
    F = jnp.where(valid, F, -jnp.inf)
    return A, F, PN, PF, tg | code_x, tg | code_yz


def _row_pass(v: _View, rows: dict, halves, inv_cols, ic, bests):
    """Slots [ic * k_n, (ic + 1) * k_n) of each half tested at every pixel of their rows: the
    nearest key so far per pixel."""
    j = ic * v.k_n + jnp.arange(v.k_n)
    out = []
    for side in (0, 1):
        hv, b = halves[side], bests[side]
        if hv is None:
            out.append(b)
            continue
        A, F, PN, PF, TX, TYZ = _slot_params(v, rows, hv, j)
        inv = inv_cols[side][None, :]
        for k in range(v.k_n):
            txn, txf = PN[:, k:k + 1] * inv, PF[:, k:k + 1] * inv
            a_k = A[:, k:k + 1]
            tn, tf = jnp.maximum(a_k, txn), jnp.minimum(F[:, k:k + 1], txf)
            tag = jnp.where(txn >= a_k, TX[:, k:k + 1], TYZ[:, k:k + 1])
            b = jnp.minimum(b, jnp.where(tn <= tf, _pack(tn, tag, v.bits), jnp.inf))
        out.append(b)
    return tuple(out)


def _frame_pass(v: _View, inv_cols, x_range, carry):
    """One frame pass: its q_n boxes, then row passes until every slot they fill is tested."""
    c, best, passes = carry
    rows = _box_rows(v, c)
    halves = [None if side == 0 and v.mid == 0 else _half_slots(v, rows, side, x_range)
              for side in (0, 1)]
    need = functools.reduce(jnp.maximum, [jnp.max(hv["cs"][:, -1])
                                          for hv in halves if hv is not None])
    n_rows, bests = jax.lax.while_loop(
        lambda rc: rc[0] * v.k_n < need,
        lambda rc: (rc[0] + 1, _row_pass(v, rows, halves, inv_cols, rc[0], rc[1])),
        (jnp.int32(1), _row_pass(v, rows, halves, inv_cols, jnp.int32(0), best)))
    return c + 1, bests, passes + n_rows


def make_renderer(cfg: SimConfig, *, row_chunk: int = DEFAULT_ROW_CHUNK,
                  frame_chunk: int = DEFAULT_FRAME_CHUNK, with_stats: bool = False,
                  batch_as_map: bool = True) -> Callable[..., Frame]:
    """The fast renderer for `cfg`: `render(prims, cam, light_dir, light_tint, ambient,
    obj_type) -> Frame`, pure, jittable and vmappable.

    `frame_chunk` boxes meeting the frustum are handled per outer pass (`_frame_pass`),
    `row_chunk` slots per half-row per inner pass (`_row_pass`); both only trade speed, never
    exactness. Yaw must be a multiple of 90 degrees (it is snapped); use `render_reference`
    for other yaws. `with_stats=True` makes it return (Frame, {frame_passes, row_passes,
    frustum_boxes}) for benchmarks and tests.

    Under `vmap` (with `batch_as_map`) the frames of a batch are rendered one after another
    (`lax.map`): each then runs only the passes it needs and its buffers stay in cache, where a
    batched while loop would run every frame for the batch's worst view (measured ~2x slower).
    """
    if row_chunk < 1 or frame_chunk < 1:
        raise ValueError(f"chunks must be >= 1, got row_chunk={row_chunk} "
                         f"frame_chunk={frame_chunk}")
    s = cfg.resolution
    off = _pixel_offsets(cfg)
    mid = s // 2
    tan_half = math.tan(math.radians(cfg.fov_deg) / 2.0)
    yoff = jnp.asarray(off)
    inv_cols = (jnp.asarray(1.0 / off[:mid]), _safe_inv(jnp.asarray(off[mid:])))
    x_range = ((float(off[0]), 0.0), (0.0, float(off[-1])))   # x'/t range seen by each half

    def render(prims: Primitives, cam: Camera, light_dir, light_tint, ambient, obj_type) -> Frame:
        _check(prims, cfg)
        p = prims.lo.shape[0]
        lo, hi, hface = _to_yawed(prims, cam)
        _, _, odd = _yaw_quadrant(cam.yaw)
        fc = _visible_boxes(prims, cam) & _in_frustum(lo, hi, cam.horizon, tan_half)
        fcs = _cumsum(fc.astype(jnp.int32))
        h = jnp.deg2rad(cam.horizon)
        dy = -yoff * jnp.cos(h) - jnp.sin(h)
        dz = jnp.cos(h) - yoff * jnp.sin(h)
        v = _View(lo=lo, hi=hi, hface=hface, fcs=fcs, xw=jnp.where(odd, 2, 0),
                  idy=_safe_inv(dy)[:, None], idz=_safe_inv(dz)[:, None],
                  yface=(2 + (dy < 0))[:, None], zface=(4 + (dz < 0))[:, None],
                  p=p, q_n=min(frame_chunk, p), k_n=row_chunk, bits=_tag_bits(p), s=s, mid=mid)
        step = functools.partial(_frame_pass, v, inv_cols, x_range)
        best0 = (jnp.full((s, mid), jnp.inf, jnp.float32),
                 jnp.full((s, s - mid), jnp.inf, jnp.float32))
        n_frame = fcs[-1]
        n_frames, best, n_rows = jax.lax.while_loop(
            lambda fc_: fc_[0] * v.q_n < n_frame, step, step((jnp.int32(0), best0, jnp.int32(0))))
        key = jnp.concatenate(best, axis=1)
        frame = _finish(prims, obj_type, key, cam, cfg, light_dir, light_tint, ambient)
        if with_stats:   # passes taken: each row pass tests row_chunk slots at every pixel
            return frame, dict(frame_passes=n_frames, row_passes=n_rows, frustum_boxes=n_frame)
        return frame

    return _one_frame_at_a_time(render) if batch_as_map else render


def _one_frame_at_a_time(render):
    """`render` whose vmap runs the batch's frames one after another (`lax.map`)."""

    @jax.custom_batching.custom_vmap
    def mapped(prims, cam, light_dir, light_tint, ambient, obj_type):
        return render(prims, cam, light_dir, light_tint, ambient, obj_type)

    @mapped.def_vmap
    def _batched(axis_size, in_batched, *args):
        full = [jax.tree.map(lambda x, b: x if b else jnp.broadcast_to(x, (axis_size,) + x.shape),
                             a, ib) for a, ib in zip(args, in_batched)]
        out = jax.lax.map(lambda a: mapped(*a), tuple(full))
        return out, jax.tree.map(lambda _: True, out)

    return mapped


def render_state(state: WorldState, cfg: SimConfig) -> Frame:
    """The agent's current view of `state` (primitives + camera + fast render)."""
    sc = state.scene
    return make_renderer(cfg)(primitives(state), camera(state, cfg.camera_height),
                              sc.light_dir, sc.light_tint, sc.ambient, sc.obj_type)

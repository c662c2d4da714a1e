"""The same mapping step written eagerly in PyTorch, for the benchmark's baseline.

Functional (no nn.Module), reading the flax parameters converted to torch tensors, so both
sides run the same weights: conv kernels HWIO -> OIHW, Dense kernels used as x @ W.
Covers what `escape_jax.mapping.mapping_step` does after frame normalisation: backbone,
pillar projection, L x (MRU, OME, FFN), map head and 2D object-feature head. The deformable
sampling is torch's `grid_sample` (bilinear, zeros, align_corners=False), the reference
algorithm of Deformable-DETR / mmcv's CPU fallback.
"""

from __future__ import annotations

import math

import numpy as np
import torch
import torch.nn.functional as F

from escape_jax.model.backbone import ARCHS, groups_for
from escape_jax.model.config import MappingConfig


def to_torch(params) -> dict:
    """Nested flax params -> nested dict of torch tensors (conv kernels to OIHW)."""
    def conv(tree):
        out = {}
        for k, v in tree.items():
            if isinstance(v, dict):
                out[k] = conv(v)
            else:
                a = np.asarray(v)
                out[k] = torch.from_numpy(np.array(
                    a.transpose(3, 2, 0, 1) if a.ndim == 4 else a))
        return out
    return conv(params["params"])


def _conv(x, p, stride=1):
    w = p["kernel"]
    pad = w.shape[-1] // 2
    return F.conv2d(x, w, p.get("bias"), stride=stride, padding=pad)


def _gn(x, p, ch):
    return F.group_norm(x, groups_for(ch), p["scale"], p["bias"], eps=1e-5)


def _dense(x, p):
    return torch.addmm(p["bias"], x.reshape(-1, x.shape[-1]), p["kernel"]).reshape(
        *x.shape[:-1], -1)


def _block(x, p, kind, feats, stride):
    if kind == "BasicBlock":
        out_ch = feats
        y = F.relu(_gn(_conv(x, p["conv1"], stride), p["norm1"], out_ch))
        y = _gn(_conv(y, p["conv2"]), p["norm2"], out_ch)
    else:
        out_ch = feats * 4
        y = F.relu(_gn(_conv(x, p["conv1"]), p["norm1"], feats))
        y = F.relu(_gn(_conv(y, p["conv2"], stride), p["norm2"], feats))
        y = _gn(_conv(y, p["conv3"]), p["norm3"], out_ch)
    if "down" in p:
        x = _gn(_conv(x, p["down"], stride), p["down_norm"], out_ch)
    return F.relu(x + y)


def backbone(x, p, cfg: MappingConfig):
    block, depths = ARCHS[cfg.backbone]
    r = p["resnet"]
    x = F.relu(_gn(_conv(x, r["stem"], 2), r["stem_norm"], cfg.width))
    x = F.max_pool2d(x, 3, 2, padding=1)
    feats = []
    for stage, depth in enumerate(depths):
        for i in range(depth):
            stride = 2 if (stage > 0 and i == 0) else 1
            x = _block(x, r[f"layer{stage + 1}_{i}"], block.__name__, cfg.width * 2 ** stage, stride)
        if stage > 0:
            feats.append(x)
    return [_gn(_conv(f, p[f"proj{i}"]), p[f"proj_norm{i}"], cfg.embed_dim)
            for i, f in enumerate(feats)]


def cell_projection(cfg: MappingConfig, pose, origin):
    """pose [B, 4], origin [B, 2] -> uv [B, N, D, 2], valid [B, N, D] (geometry.py's rules)."""
    b = pose.shape[0]
    th, h = torch.deg2rad(pose[:, 2]), torch.deg2rad(pose[:, 3])
    st, ct, sh, ch = torch.sin(th), torch.cos(th), torch.sin(h), torch.cos(h)
    z = torch.zeros_like(th)
    r = torch.stack([torch.stack([ct, z, -st], -1), torch.stack([-st * sh, -ch, -ct * sh], -1),
                     torch.stack([st * ch, -sh, ct * ch], -1)], 1)              # B, 3, 3
    cam = torch.stack([pose[:, 0], torch.full_like(th, cfg.camera_height), pose[:, 1]], -1)
    g, d = cfg.grid_size, cfg.n_ref
    offs = (torch.arange(g, dtype=torch.float32) - g // 2) * cfg.cell
    xs = origin[:, 0, None] + offs
    zs = origin[:, 1, None] + offs
    ys = cfg.pillar_lo + (torch.arange(d, dtype=torch.float32) + 0.5) / d * (cfg.pillar_hi - cfg.pillar_lo)
    pts = torch.stack(torch.broadcast_tensors(xs[:, :, None, None], ys[None, None, None, :],
                                              zs[:, None, :, None]), -1)        # B, G, G, D, 3
    rel = pts.reshape(b, -1, 3) - cam[:, None]
    c = torch.einsum("bij,bnj->bni", r, rel)
    f = 0.5 * cfg.image_size / math.tan(math.radians(cfg.fov_deg) / 2)
    depth = c[..., 2]
    uv = (f * c[..., :2] / depth.clamp_min(1e-5)[..., None] + 0.5 * cfg.image_size) / cfg.image_size
    valid = (depth > 1e-5) & ((uv > 0) & (uv < 1)).all(-1)
    return uv.reshape(b, g * g, d, 2), valid.reshape(b, g * g, d)


def msda(value, shapes, loc, attn):
    """value [B, S, M, Dh]; loc [B, Q, M, L, P, 2]; attn [B, Q, M, L, P] -> [B, Q, M*Dh]."""
    b, _, m, dh = value.shape
    q, nl, p = loc.shape[1], loc.shape[3], loc.shape[4]
    grids = 2 * loc - 1
    outs, start = [], 0
    for lvl, (h, w) in enumerate(shapes):
        v = value[:, start:start + h * w].permute(0, 2, 3, 1).reshape(b * m, dh, h, w)
        start += h * w
        g = grids[:, :, :, lvl].permute(0, 2, 1, 3, 4).reshape(b * m, q, p, 2)
        outs.append(F.grid_sample(v, g, mode="bilinear", padding_mode="zeros", align_corners=False))
    s = torch.stack(outs, -2)                                                  # BM, Dh, Q, L, P
    a = attn.permute(0, 2, 1, 3, 4).reshape(b * m, 1, q, nl, p)
    out = (s * a).sum((-1, -2)).reshape(b, m * dh, q)
    return out.permute(0, 2, 1)


def ome(q, levels, uv, hit, p, cfg):
    b, n, c = q.shape
    m, d, pz = cfg.num_heads, cfg.n_ref, cfg.ome_points
    shapes = [f.shape[-2:] for f in levels]
    nl, npt = len(levels), pz * d
    flat = torch.cat([f.flatten(2).transpose(1, 2) + p["level_embed"][i]
                      for i, f in enumerate(levels)], 1)
    value = _dense(flat, p["value_proj"]).reshape(b, -1, m, c // m)
    off = _dense(q, p["sampling_offsets"]).reshape(b, n, m, nl, pz, d, 2)
    norm = torch.tensor([[w, h] for h, w in shapes], dtype=torch.float32)
    loc = uv[:, :, None, None, None] + off / norm[None, None, None, :, None, None]
    loc = loc.reshape(b, n, m, nl, npt, 2)
    attn = torch.softmax(_dense(q, p["attention_weights"]).reshape(b, n, m, nl * npt), -1)
    out = msda(value, shapes, loc, attn.reshape(b, n, m, nl, npt)) * hit[..., None]
    return _dense(out, p["output_proj"])


def mru(q, prev, pos, p, cfg):
    b, n, c = q.shape
    g, m, npt = cfg.grid_size, cfg.num_heads, cfg.mru_points
    value = torch.stack([_dense(prev, p["value_proj"]), _dense(q, p["value_proj"])], 1)
    value = value.reshape(b * 2, n, m, c // m)
    head_in = torch.cat([prev, q + pos], -1)
    off = _dense(head_in, p["sampling_offsets"]).reshape(b, n, 2, m, 1, npt, 2)
    ctr = (torch.arange(g, dtype=torch.float32) + 0.5) / g
    ix, iz = torch.meshgrid(ctr, ctr, indexing="ij")
    ref = torch.stack([iz, ix], -1).reshape(1, n, 1, 1, 1, 1, 2)
    loc = (ref + off / g).permute(0, 2, 1, 3, 4, 5, 6).reshape(b * 2, n, m, 1, npt, 2)
    attn = torch.softmax(_dense(head_in, p["attention_weights"]).reshape(b, n, 2, m, npt), -1)
    attn = attn.permute(0, 2, 1, 3, 4).reshape(b * 2, n, m, 1, npt)
    out = msda(value, [(g, g)], loc, attn).reshape(b, 2, n, c).mean(1)
    return _dense(out, p["output_proj"])


def _ln(x, p):
    return F.layer_norm(x, x.shape[-1:], p["scale"], p["bias"], eps=1e-5)


def step(tp, cfg: MappingConfig, x, pose, origin, prev):
    """x [B, 3, S, S] normalised; pose [B, 4]; origin [B, 2]; prev [B, N, C]
    -> (memory [B, N, C], map logits [B, N, K], feat2d [B, D, h, w], hit [B, N])."""
    levels = backbone(x, tp["backbone"], cfg)
    uv, valid = cell_projection(cfg, pose, origin)
    hit = valid.any(-1).float()
    e = tp["encoder"]
    g, half = cfg.grid_size, cfg.embed_dim // 2
    pos = torch.cat([e["pos"]["col"][None].expand(g, g, half),
                     e["pos"]["row"][:, None].expand(g, g, half)], -1).reshape(1, g * g, -1)
    q = tp["queries"][None].expand(x.shape[0], -1, -1)
    for i in range(cfg.num_layers):
        lp = e[f"layer{i}"]
        if cfg.use_mru:
            q = _ln(q + mru(q, prev, pos, lp["mru"], cfg), lp["norm1"])
        if cfg.use_ome:
            q = _ln(q + ome(q, levels, uv, hit, lp["ome"], cfg), lp["norm2"])
        y = _dense(F.relu(_dense(q, lp["ffn"]["fc1"])), lp["ffn"]["fc2"])
        q = _ln(q + y, lp["norm3"])
    mh = tp["map_head"]
    logits = _dense(F.relu(_dense(q, mh["fc1"])), mh["fc2"])
    top = levels[-1]
    for f in reversed(levels[:-1]):
        top = f + F.interpolate(top, size=f.shape[-2:], mode="bilinear", align_corners=False)
    ph = tp["pixel_head"]
    y = F.relu(_gn(_conv(top, ph["conv1"]), ph["norm1"], cfg.mask_dim))
    return q, logits, _conv(y, ph["conv2"]), hit

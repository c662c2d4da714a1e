"""Pictures of rendered frames for people: RGB, semantic classes and depth side by side.

Host-side NumPy/OpenCV only (never inside jitted code). The semantic palette is fixed for the
project, so a class has the same colour in every picture.
"""

from __future__ import annotations

import colorsys
import os

import cv2
import numpy as np

from escape_jax.categories import CLASSES, FLOOR_CLASS, OTHER_CLASS
from escape_jax.errors import UserError


def semantic_palette() -> np.ndarray:
    """u8[87,3] RGB colour per class: golden-ratio hues; Floor light grey, Other dark grey."""
    pal = np.zeros((len(CLASSES), 3), np.uint8)
    for i in range(len(CLASSES)):
        h = (i * 0.61803398875) % 1.0
        s = 0.55 + 0.35 * ((i * 7) % 3) / 2.0
        v = 0.65 + 0.3 * ((i * 5) % 4) / 3.0
        pal[i] = np.round(np.array(colorsys.hsv_to_rgb(h, s, v)) * 255)
    pal[FLOOR_CLASS] = (200, 200, 200)
    pal[OTHER_CLASS] = (70, 70, 70)
    return pal


def colorize_semantic(semantic) -> np.ndarray:
    """i32[H,W] class ids -> u8[H,W,3]."""
    sem = np.asarray(semantic)
    if sem.ndim != 2:
        raise ValueError(f"semantic image must be [H,W], got shape {sem.shape}")
    if sem.size and (sem.min() < 0 or sem.max() >= len(CLASSES)):
        raise ValueError(f"semantic ids must be in [0, {len(CLASSES)}), got "
                         f"[{sem.min()}, {sem.max()}]")
    return semantic_palette()[sem]


def colorize_depth(depth, max_depth: float | None = None) -> np.ndarray:
    """f32[H,W] metres -> u8[H,W,3] (turbo colour map, near = blue; 0 = no hit, black)."""
    d = np.asarray(depth, np.float32)
    if d.ndim != 2:
        raise ValueError(f"depth image must be [H,W], got shape {d.shape}")
    valid = d > 0
    top = max_depth if max_depth is not None else (float(d[valid].max()) if valid.any() else 1.0)
    u8 = np.round(np.clip(d / max(top, 1e-6), 0.0, 1.0) * 255).astype(np.uint8)
    rgb = cv2.applyColorMap(u8, cv2.COLORMAP_TURBO)[..., ::-1]
    return np.where(valid[..., None], rgb, 0).astype(np.uint8)


def frame_panel(frame, max_depth: float | None = None) -> np.ndarray:
    """u8[H,3W,3]: the frame's RGB, semantic colours and colour-mapped depth, left to right."""
    rgb = np.asarray(frame.rgb)
    if rgb.ndim != 3 or rgb.shape[-1] != 3 or rgb.dtype != np.uint8:
        raise ValueError(f"frame.rgb must be u8[H,W,3] (one frame, not a batch), got "
                         f"{rgb.dtype}{list(rgb.shape)}")
    return np.concatenate([rgb, colorize_semantic(frame.semantic),
                           colorize_depth(frame.depth, max_depth)], axis=1)


def save_png(path: str, img) -> None:
    """Write an RGB (u8[H,W,3]) or grey (u8[H,W]) image as PNG; makes the folder if needed."""
    arr = np.asarray(img)
    if arr.dtype != np.uint8 or arr.ndim not in (2, 3) or (arr.ndim == 3 and arr.shape[-1] != 3):
        raise ValueError(f"save_png wants u8[H,W,3] or u8[H,W], got {arr.dtype}{list(arr.shape)}")
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    out = arr[..., ::-1] if arr.ndim == 3 else arr
    if not cv2.imwrite(path, np.ascontiguousarray(out)):
        raise UserError(f"could not write {path}: give a writable path ending in .png")

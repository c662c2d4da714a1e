"""Training windows that give the memory no shortcut through cell identity (issue 22).

A memory of G x G learned queries over a start-centred grid can fit a window's map from the
cell indices alone: the same layout lies at the same cells every time. Moving the grid's
origin by whole cells (`origin_shifts`, applied by `TrajectoryDataset.window_arrays`, which
re-lifts the label into the moved grid) and turning the world by quarter turns about the
grid's centre (`quarter_turns`: label cells and poses turned together, an exact rigid motion,
so the frames stay the same) leave only the frames and the camera pose to say what lies where.
`black_frames` is the control: what a model fits without seeing.
"""

from __future__ import annotations

import numpy as np


def origin_shifts(rng: np.random.Generator, batch: int, max_cells: int, cell: float) -> np.ndarray:
    """f32[batch, 2]: whole-cell origin shifts (metres), uniform in [-max_cells, max_cells]."""
    return (rng.integers(-max_cells, max_cells + 1, size=(batch, 2)) * cell).astype(np.float32)


def grid_pivot(grid: int, cell: float) -> float:
    """The world x (= z) of the grid's geometric centre relative to its origin cell's centre:
    quarter turns about it map the cell lattice onto itself (half a cell off when G is even)."""
    return ((grid - 1) / 2 - grid // 2) * cell


def turn_poses(pose: np.ndarray, k: int, pivot: float) -> np.ndarray:
    """Poses f32[..., 4] (x, z, yaw, horizon) turned by k quarter turns, (x, z) -> (-z, x) each
    about (pivot, pivot): the turn np.rot90 applies to [ix, iz] cells; yaw falls by 90 each."""
    out = np.array(pose, np.float32, copy=True)
    x, z = out[..., 0] - pivot, out[..., 1] - pivot
    for _ in range(k % 4):
        x, z = -z, x
    out[..., 0], out[..., 1] = x + pivot, z + pivot
    out[..., 2] = np.mod(out[..., 2] - 90.0 * k, 360.0)
    return out


def quarter_turns(window: dict, turns: np.ndarray, grid: int, cell: float) -> dict:
    """A batch of windows (pose [B, T, 4], map_label [B, T, G, G, K]) with window b's world
    turned by turns[b] quarter turns about the grid's centre; frames are unchanged."""
    pivot = grid_pivot(grid, cell)
    out = dict(window)
    out["pose"] = np.stack([turn_poses(p, int(k), pivot) for p, k in zip(window["pose"], turns)])
    out["map_label"] = np.stack([np.rot90(m, int(k), axes=(1, 2))
                                 for m, k in zip(window["map_label"], turns)])
    return out


def black_frames(window: dict) -> dict:
    """The window with every frame black (same poses and labels): the no-vision control."""
    return {**window, "rgb": np.zeros_like(window["rgb"])}

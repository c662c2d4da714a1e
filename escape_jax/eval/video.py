"""Per-episode MP4s of the agent (`escape evaluate --video DIR`), drawn with OpenCV.

Each frame: the RGB view with the interaction mask in red | the agent's map (the most likely
class per cell in the semantic palette, unmapped cells black), the cells it stood on in white,
the current target cells in yellow, the agent in red; the subgoal and the mode as text.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from escape_jax.sim.viz import semantic_palette

FPS = 5


class EpisodeVideo:
    def __init__(self, path: Path, size: int = 300):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.size = size
        self.writer = cv2.VideoWriter(str(self.path), cv2.VideoWriter_fourcc(*"mp4v"), FPS,
                                      (2 * size, size + 24))

    def add(self, rgb, mask, view, policy) -> None:
        s = self.size
        img = cv2.resize(np.asarray(rgb, np.uint8), (s, s), interpolation=cv2.INTER_NEAREST)
        if mask is not None:
            m = cv2.resize(np.asarray(mask, np.uint8), (s, s),
                           interpolation=cv2.INTER_NEAREST).astype(bool)
            img[m] = (0.5 * img[m] + [127, 0, 0]).astype(np.uint8)
        top = np.asarray(view.top)
        pal = np.vstack([semantic_palette(), np.zeros((256 - len(semantic_palette()), 3),
                                                      np.uint8)])
        grid = pal[top].copy()
        grid[policy.nav.visited] = 255
        targets = policy._target_cells(view)
        grid[targets] = (255, 255, 0)
        c = policy._cell()
        grid[c] = (255, 0, 0)
        grid = _crop(grid, (top != 255) | policy.nav.visited)
        # rows of the picture run along -z (up = the start's heading), columns along +x
        pic = cv2.resize(np.ascontiguousarray(np.flipud(grid.transpose(1, 0, 2))), (s, s),
                         interpolation=cv2.INTER_NEAREST)
        out = np.zeros((s + 24, 2 * s, 3), np.uint8)
        out[:s, :s], out[:s, s:] = img, pic
        g = policy.subgoal()
        text = (f"{policy.k + 1}/{len(policy.subgoals)} {g[0]}({g[1]})" if g else "done")
        cv2.putText(out, f"{text}  [{policy.mode or '-'}]", (4, s + 17),
                    cv2.FONT_HERSHEY_SIMPLEX, 0.45, (255, 255, 255), 1, cv2.LINE_AA)
        self.writer.write(cv2.cvtColor(out, cv2.COLOR_RGB2BGR))

    def close(self, line: dict | None = None) -> None:
        self.writer.release()


def _crop(grid: np.ndarray, seen: np.ndarray, least: int = 24, margin: int = 3) -> np.ndarray:
    """The square of the map around what has been seen (at least `least` cells a side)."""
    if not seen.any():
        return grid
    idx = np.argwhere(seen)
    lo, hi = idx.min(0) - margin, idx.max(0) + margin + 1
    side = max(least, int((hi - lo).max()))
    centre = (lo + hi) // 2
    a = np.clip(centre - side // 2, 0, np.array(grid.shape[:2]) - side)
    return grid[a[0]:a[0] + side, a[1]:a[1] + side]

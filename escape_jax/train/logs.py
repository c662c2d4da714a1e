"""Metrics as JSON lines, and a PNG of the loss curves drawn with OpenCV (no plotting deps)."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np


class MetricsLog:
    """Append-only `metrics.jsonl` in the workdir; one object per logged step."""

    def __init__(self, workdir: str | Path):
        self.path = Path(workdir) / "metrics.jsonl"
        self.path.parent.mkdir(parents=True, exist_ok=True)

    def write(self, **row) -> None:
        with self.path.open("a") as f:
            f.write(json.dumps({k: (float(v) if hasattr(v, "__float__") else v)
                                for k, v in row.items()}) + "\n")

    def read(self) -> list[dict]:
        if not self.path.exists():
            return []
        return [json.loads(line) for line in self.path.open() if line.strip()]


def plot_curves(rows: list[dict], keys: list[str], out: str | Path, size=(640, 400)) -> Path:
    """Draw `keys` against `step` (log-scaled y) and write a PNG."""
    w, h = size
    img = np.full((h, w, 3), 255, np.uint8)
    pad = 40
    colors = [(200, 60, 30), (30, 140, 30), (30, 30, 200), (150, 0, 150)]
    series = {k: [(r["step"], r[k]) for r in rows if k in r and r[k] > 0] for k in keys}
    pts = [p for s in series.values() for p in s]
    if pts:
        xs = np.array([p[0] for p in pts], float)
        ys = np.log10(np.array([p[1] for p in pts], float))
        x0, x1 = xs.min(), max(xs.max(), xs.min() + 1)
        y0, y1 = ys.min(), max(ys.max(), ys.min() + 1e-3)
        for i, (k, s) in enumerate(series.items()):
            if len(s) < 1:
                continue
            p = np.array([[pad + (x - x0) / (x1 - x0) * (w - 2 * pad),
                           h - pad - (np.log10(y) - y0) / (y1 - y0) * (h - 2 * pad)] for x, y in s],
                         np.int32)
            cv2.polylines(img, [p], False, colors[i % 4], 2)
            cv2.putText(img, k, (pad + 5, 20 + 18 * i), cv2.FONT_HERSHEY_SIMPLEX, 0.5, colors[i % 4], 1)
        cv2.putText(img, f"step {int(x0)}..{int(x1)}   log10 loss {y0:.2f}..{y1:.2f}",
                    (pad, h - 12), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 1)
    cv2.rectangle(img, (pad, pad), (w - pad, h - pad), (0, 0, 0), 1)
    out = Path(out)
    cv2.imwrite(str(out), img)
    return out

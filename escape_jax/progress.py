"""A dependency-free progress bar for long host loops (writes to stderr, one line, in place)."""

from __future__ import annotations

import sys
import time


class Progress:
    """`with Progress(total, "label") as p: ... p.update(1, loss=0.3)`.

    `start` counts items done before this run (a resumed job): they fill the bar but not the rate.
    """

    def __init__(self, total: int | None, label: str = "", stream=None, every: float = 0.5,
                 quiet: bool = False, start: int = 0):
        self.total, self.label, self.n, self.start = total, label, start, start
        self.stream = stream or sys.stderr
        self.quiet = quiet
        self.every, self.t0, self.last = every, time.perf_counter(), 0.0
        self.fields: dict[str, float] = {}

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        if self.quiet:
            return
        self._draw(force=True)
        self.stream.write("\n")
        self.stream.flush()

    def update(self, n: int = 1, **fields: float) -> None:
        self.n += n
        self.fields.update(fields)
        self._draw()

    def _draw(self, force: bool = False) -> None:
        now = time.perf_counter()
        if self.quiet or (not force and now - self.last < self.every):
            return
        self.last = now
        dt = max(now - self.t0, 1e-9)
        rate = (self.n - self.start) / dt
        if self.total:
            frac = min(self.n / self.total, 1.0)
            bar = "#" * int(24 * frac) + "-" * (24 - int(24 * frac))
            eta = (self.total - self.n) / rate if rate > 0 else float("inf")
            head = f"{self.label} [{bar}] {self.n}/{self.total} eta {eta:5.0f}s"
        else:
            head = f"{self.label} {self.n}"
        extra = " ".join(f"{k}={v:.4g}" for k, v in self.fields.items())
        self.stream.write(f"\r{head} {rate:.1f}/s {extra}")
        self.stream.flush()

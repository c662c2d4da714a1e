"""Frozen configuration dataclasses with named presets.

Static fields fix array shapes (capacities, resolution); everything here is hashable so a config
can be a `static_argnums` of `jax.jit`. Override a preset with `dataclasses.replace` or
`with_overrides`, which rejects unknown keys by name.
"""

from __future__ import annotations

import dataclasses
from typing import Any


def with_overrides(cfg, **overrides: Any):
    """`dataclasses.replace` that names the unknown key instead of a TypeError deep inside."""
    names = {f.name for f in dataclasses.fields(cfg)}
    unknown = sorted(set(overrides) - names)
    if unknown:
        raise ValueError(f"unknown config key(s) {unknown} for {type(cfg).__name__}; "
                         f"known: {sorted(names)}")
    return dataclasses.replace(cfg, **overrides)


@dataclasses.dataclass(frozen=True)
class SimConfig:
    """The embedded simulator: capacities (static shapes) and ALFRED's agent settings."""

    resolution: int = 300          # square image side in pixels
    fov_deg: float = 60.0          # THOR 2.1.0's fixed field of view
    camera_height: float = 1.576   # metres above the floor (HLSM's figure; ALFRED cameraY)
    max_boxes: int = 256           # primitives per scene
    max_objects: int = 128         # object instances per scene (slice slots included)
    grid_size: int = 64            # navigation grid side, cells of `cell` metres
    cell: float = 0.25             # ALFRED's gridSize
    visibility_distance: float = 1.5
    max_steps: int = 1000
    max_fails: int = 10
    horizon_min: int = -30
    horizon_max: int = 60
    slices_per_object: int = 3     # slice instances reserved for each sliceable object

    @classmethod
    def tiny(cls, **kw) -> "SimConfig":
        return with_overrides(cls(resolution=64, max_boxes=128, max_objects=80, grid_size=32), **kw)

    @classmethod
    def default(cls, **kw) -> "SimConfig":
        return with_overrides(cls(), **kw)

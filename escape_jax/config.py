"""Frozen configuration dataclasses with named presets.

Static fields fix array shapes (capacities, resolution); everything here is hashable so a config
can be a `static_argnums` of `jax.jit`. Override a preset with `dataclasses.replace` or
`with_overrides`, which rejects unknown keys by name.
"""

from __future__ import annotations

import dataclasses
import types
import typing
from typing import Any

from escape_jax.errors import UserError

# ALFRED's camera and grid, the one place these numbers are written: SimConfig's fields and
# every default that means "ALFRED's" read them.
CAMERA_HEIGHT = 1.576   # metres above the floor (HLSM's figure; ALFRED's cameraY)
CELL = 0.25             # metres, ALFRED's gridSize (one MoveAhead)
FOV_DEG = 60.0          # THOR 2.1.0's fixed field of view

_BOOLS = {"true": True, "1": True, "yes": True, "false": False, "0": False, "no": False}


def _cast(text: str, kind):
    """`text` as a value of the annotation `kind` (bool, int, float, str, X | None,
    tuple[X, ...]); a ValueError when it is not one."""
    args = typing.get_args(kind)
    if isinstance(kind, types.UnionType) or typing.get_origin(kind) is typing.Union:
        if text.lower() == "none" and type(None) in args:
            return None
        return _cast(text, next(a for a in args if a is not type(None)))
    if typing.get_origin(kind) is tuple:
        return tuple(_cast(t.strip(), args[0]) for t in text.split(",") if t.strip())
    if kind is bool:
        if text.lower() not in _BOOLS:
            raise ValueError(f"not a bool: {text!r}")
        return _BOOLS[text.lower()]
    return kind(text)


def parse_overrides(cls, pairs) -> dict:
    """KEY=VALUE strings -> {field: value} for the dataclass `cls`, each value cast to its
    field's declared type ("3" stays a str for a str field, "0.5" is refused for an int one)."""
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    out = {}
    for pair in pairs or []:
        key, eq, text = pair.partition("=")
        if not eq:
            raise UserError(f"expected KEY=VALUE, got {pair!r}")
        if key not in names:
            raise UserError(f"unknown config key {key!r} for {cls.__name__}; known: "
                             f"{sorted(names)}")
        try:
            out[key] = _cast(text, hints[key])
        except ValueError:
            kind = getattr(hints[key], "__name__", str(hints[key]))
            raise UserError(f"{cls.__name__}.{key} must be {kind}, got {text!r}") from None
    return out


def with_overrides(cfg, **overrides: Any):
    """`dataclasses.replace` that names the unknown key instead of a TypeError deep inside."""
    names = {f.name for f in dataclasses.fields(cfg)}
    unknown = sorted(set(overrides) - names)
    if unknown:
        raise UserError(f"unknown config key(s) {unknown} for {type(cfg).__name__}; "
                         f"known: {sorted(names)}")
    return dataclasses.replace(cfg, **overrides)


@dataclasses.dataclass(frozen=True)
class SimConfig:
    """The embedded simulator: capacities (static shapes) and ALFRED's agent settings."""

    resolution: int = 300          # square image side in pixels
    fov_deg: float = FOV_DEG
    camera_height: float = CAMERA_HEIGHT
    max_boxes: int = 256           # primitives per scene
    max_objects: int = 128         # object instances per scene (slice slots included)
    grid_size: int = 64            # navigation grid side, cells of `cell` metres
    cell: float = CELL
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

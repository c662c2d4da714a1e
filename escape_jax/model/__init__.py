"""Pure flax modules of ESCAPE's episodic spatial memory (see docs/mapping.md)."""

from escape_jax.model.config import MappingConfig

__all__ = ["MappingConfig"]

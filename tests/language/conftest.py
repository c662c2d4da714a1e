"""Shared fixtures of the language tests."""

import jax
import pytest


@pytest.fixture(scope="module")
def fast_compile():
    """Training steps compile 2-3x faster without XLA's optimisations (flax's test trick);
    for modules that train parsers (`pytestmark = pytest.mark.usefixtures("fast_compile")`)."""
    old = jax.config.read("jax_disable_most_optimizations")
    jax.config.update("jax_disable_most_optimizations", True)
    yield
    jax.config.update("jax_disable_most_optimizations", old)

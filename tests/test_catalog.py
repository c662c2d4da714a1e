"""Scene specs: every kind loads, a bad one says what is wrong with it."""

import ast
from pathlib import Path

import pytest

from escape_jax.catalog import load_scene
from escape_jax.config import SimConfig

SIM = Path(__file__).resolve().parent.parent / "escape_jax" / "sim"


@pytest.mark.parametrize("spec, says", [
    ("Castle:1", "unknown scene 'Castle:1'"),
    ("Kitchen:abc", "the seed after ':' must be a whole number, e.g. Kitchen:3"),
    ("FloorPlan9999", "unknown floor plan 'FloorPlan9999': the 108 with layouts"),
    ("FloorPlanX", "unknown floor plan 'FloorPlanX'"),
])
def test_bad_specs_are_value_errors(spec, says):
    with pytest.raises(ValueError, match=says):
        load_scene(spec, SimConfig.tiny())


def test_a_procedural_seed_comes_from_the_spec_or_the_argument():
    a, info = load_scene("Bedroom:2", SimConfig.tiny())
    b, _ = load_scene("Bedroom", SimConfig.tiny(), seed=2)
    assert info.name and (a.agent_xz == b.agent_xz).all()


def test_the_simulator_imports_nothing_above_it():
    allowed = {"escape_jax.categories", "escape_jax.config", "escape_jax.errors",
               "escape_jax.geometry"}
    for f in sorted(SIM.glob("*.py")):
        for node in ast.walk(ast.parse(f.read_text())):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module == "escape_jax":
                names = [f"escape_jax.{a.name}" for a in node.names]
            else:
                names = [node.module] if isinstance(node, ast.ImportFrom) else []
            for name in names:
                if name.startswith("escape_jax") and not name.startswith("escape_jax.sim"):
                    assert name in allowed, f"sim/{f.name} imports {name}"

"""Shared fixtures: two small valid_seen floor plans, built once per test session."""

import functools

import pytest

from escape_jax.alfred.data import load_trajectories
from escape_jax.alfred import scenes

KITCHEN, BEDROOM = "FloorPlan24", "FloorPlan302"


@functools.lru_cache(maxsize=None)
def _valid_seen():
    return load_trajectories("valid_seen")


@functools.lru_cache(maxsize=None)
def _built(fp):
    trajs = [t for t in _valid_seen() if t["scene"]["floor_plan"] == fp]
    cfg = scenes.alfred_config()
    scene, info = scenes.build_scene(fp, trajs, cfg=cfg)
    return trajs, scene, info, cfg


@pytest.fixture(scope="session")
def valid_seen():
    return _valid_seen()


@pytest.fixture(scope="session")
def kitchen():
    return _built(KITCHEN)


@pytest.fixture(scope="session")
def bedroom():
    return _built(BEDROOM)

"""Shared set-up for simulator tests: the toy kitchen and synthetic views of single objects."""

import jax.numpy as jnp

from escape_jax.config import SimConfig
from escape_jax.sim.toy import toy_state

CFG = SimConfig.tiny(resolution=32)


def kitchen_state(xz=(1.0, 2.25), yaw=0, horizon=30):
    return toy_state(CFG, xz, yaw, horizon)


def view_of(obj, res=CFG.resolution):
    """An instance image in which `obj` fills the centre and nothing else is seen."""
    inst = jnp.full((res, res), -1, jnp.int32)
    return inst.at[res // 4: 3 * res // 4, res // 4: 3 * res // 4].set(obj)

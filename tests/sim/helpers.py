"""Shared set-up for simulator tests: the toy kitchen and synthetic views of single objects."""

import jax.numpy as jnp

from escape_jax.config import SimConfig
from escape_jax.sim.state import initial_state
from escape_jax.sim.toy import toy_kitchen, toy_parents

CFG = SimConfig.tiny(resolution=32)


def kitchen_state(xz=(1.0, 2.25), yaw=0, horizon=30):
    scene, info, o = toy_kitchen(CFG)
    st = initial_state(scene, xz, yaw, horizon)
    parent = st.obj_parent
    for child, par in toy_parents(o).items():
        parent = parent.at[child].set(par)
    return st.replace(obj_parent=parent), info, o


def view_of(obj, res=CFG.resolution):
    """An instance image in which `obj` fills the centre and nothing else is seen."""
    inst = jnp.full((res, res), -1, jnp.int32)
    return inst.at[res // 4: 3 * res // 4, res // 4: 3 * res // 4].set(obj)

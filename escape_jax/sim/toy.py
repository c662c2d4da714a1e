"""A small hand-built kitchen with one of every kind of interaction, for tests and examples.

Layout (metres, floor at y = 0): the agent walks a 2.5 x 2.5 m square of cells x, z in
[0, 2.25]. Along the +z wall (z ~ 2.6..3.2) stand, from left to right: a fridge, a counter with
an apple, a knife, a mug and a microwave on it, and a sink basin with a faucet. A desk lamp
stands on a side table at the -x wall. A cabinet under the left of the counter holds a plate.
"""

from __future__ import annotations

from escape_jax.config import SimConfig
from escape_jax.sim.builder import SceneBuilder, add_openable

FRONT_MINUS_Z = 4  # the fronts of things along the +z wall face the agent (-z)


def toy_kitchen(cfg: SimConfig, seed: int = 0):
    """(Scene, SceneInfo, objects): `objects` maps a short name to the object index."""
    sb = SceneBuilder("toy_kitchen", seed=seed, room_type="Kitchen")
    sb.nav = {(gx, gz) for gx in range(10) for gz in range(10)}
    o = {}
    sb.add_block("Floor", [-0.6, -0.02, -0.6], [3.0, 0.0, 3.4])
    sb.add_block("Ceiling", [-0.6, 2.6, -0.6], [3.0, 2.62, 3.4])
    sb.add_block("Wall", [-0.62, 0.0, -0.6], [-0.6, 2.6, 3.4])
    sb.add_block("Wall", [3.0, 0.0, -0.6], [3.02, 2.6, 3.4])
    sb.add_block("Wall", [-0.6, 0.0, 3.4], [3.0, 2.6, 3.42])
    sb.add_block("Wall", [-0.6, 0.0, -0.62], [3.0, 2.6, -0.6])
    o["fridge"] = add_openable(sb, "Fridge", [-0.4, 0.0, 2.6], [0.4, 1.8, 3.3], FRONT_MINUS_Z)
    o["counter"] = sb.add_block("CounterTop", [0.45, 0.85, 2.6], [2.2, 0.9, 3.3])
    sb.add_box(o["counter"], [1.05, 0.0, 2.6], [2.2, 0.85, 3.3], shade=0.8)
    o["cabinet"] = add_openable(sb, "Cabinet", [0.5, 0.02, 2.65], [1.0, 0.8, 3.25], FRONT_MINUS_Z)
    o["apple"] = sb.add_block("Apple", [0.60, 0.90, 2.75], [0.68, 0.98, 2.83])
    sb.add_slices(o["apple"], cfg.slices_per_object)
    o["knife"] = sb.add_block("Knife", [0.85, 0.90, 2.75], [1.10, 0.92, 2.80])
    o["mug"] = sb.add_block("Mug", [1.25, 0.90, 2.75], [1.33, 1.00, 2.83])
    o["microwave"] = add_openable(sb, "Microwave", [1.5, 0.9, 2.8], [2.0, 1.2, 3.2], FRONT_MINUS_Z)
    o["sink"] = sb.add_object("SinkBasin", [2.3, 0.7, 2.6], [2.9, 0.9, 3.2],
                              surface=([2.35, 0.72, 2.65], [2.85, 0.72, 3.15]))
    sb.add_box(o["sink"], [2.3, 0.0, 2.6], [2.9, 0.72, 3.2])
    o["faucet"] = sb.add_block("Faucet", [2.55, 0.9, 3.15], [2.65, 1.1, 3.25])
    sb.link_basin(o["faucet"], o["sink"])
    o["table"] = sb.add_block("SideTable", [-0.55, 0.0, 0.6], [-0.1, 0.6, 1.1])
    o["lamp"] = sb.add_block("DeskLamp", [-0.4, 0.6, 0.75], [-0.25, 1.0, 0.9])
    o["plate"] = sb.add_block("Plate", [0.6, 0.04, 2.8], [0.9, 0.06, 3.1])
    scene, info = sb.build(cfg)
    return scene, info, o


def toy_state(cfg: SimConfig, xz=(1.0, 1.0), yaw: int = 0, horizon: int = 30, seed: int = 0):
    """(WorldState, SceneInfo, objects) of the toy kitchen with its objects in their places."""
    from escape_jax.sim.state import initial_state

    scene, info, o = toy_kitchen(cfg, seed=seed)
    st = initial_state(scene, xz, yaw, horizon)
    parent = st.obj_parent
    for child, par in toy_parents(o).items():
        parent = parent.at[child].set(par)
    return st.replace(obj_parent=parent), info, o


def toy_parents(o: dict) -> dict:
    """Initial parent receptacles of the toy kitchen's small objects (child -> parent)."""
    return {o["apple"]: o["counter"], o["knife"]: o["counter"], o["mug"]: o["counter"],
            o["lamp"]: o["table"], o["plate"]: o["cabinet"]}

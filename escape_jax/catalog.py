"""Name a scene, get a ready world state: the toy kitchen, a procedural room, or an ALFRED floor plan.

Specs: `toy`; `Kitchen:SEED`, `LivingRoom:SEED`, `Bedroom:SEED`, `Bathroom:SEED` (procedural
houses); `FloorPlanN` (ALFRED, set up as the first trajectory of that plan in `split` starts).
It sits above `sim` and `alfred` because it names scenes of both; the simulator itself knows
nothing of ALFRED.
"""

from __future__ import annotations

from escape_jax.config import SimConfig
from escape_jax.errors import UserError
from escape_jax.sim.rooms import ROOM_TYPES

SPECS = "toy, <RoomType>:<seed> (RoomType one of " + ", ".join(ROOM_TYPES) + "), or FloorPlanN"


def load_scene(spec: str, cfg: SimConfig, seed: int = 0, split: str = "train"):
    """(WorldState, SceneInfo) for a scene spec; unknown specs raise a ValueError."""
    if spec == "toy":
        from escape_jax.sim.toy import toy_state

        state, info, _ = toy_state(cfg, seed=seed)
        return state, info
    room, _, s = spec.partition(":")
    if room in ROOM_TYPES:
        from escape_jax.sim.procgen import generate_episode

        if s and not s.isdigit():
            raise UserError(f"scene {spec!r}: the seed after ':' must be a whole number, "
                             f"e.g. {room}:3")
        state, info, _task = generate_episode(room, int(s) if s else seed, cfg)
        return state, info
    if spec.startswith("FloorPlan"):
        return _floor_plan(spec, cfg, split)
    raise UserError(f"unknown scene {spec!r}: use {SPECS}")


def _floor_plan(name: str, cfg: SimConfig, split: str):
    from escape_jax.alfred.data import LAYOUTS_DIR, floor_plans, load_trajectories
    from escape_jax.alfred.episode import setup_episode
    from escape_jax.alfred.scenes import build_scene

    known = floor_plans()
    if name not in known:
        raise UserError(f"unknown floor plan {name!r}: the {len(known)} with layouts in "
                         f"{LAYOUTS_DIR} run from {known[0]} to {known[-1]}")
    trajs = [t for t in load_trajectories(split) if t["scene"]["floor_plan"] == name]
    if not trajs:
        raise UserError(f"{name} has no {split} trajectory to set its objects up from; "
                         f"pick another floor plan")
    scene, info = build_scene(name, trajs, cfg=cfg)
    return setup_episode(scene, info, trajs[0], cfg), info

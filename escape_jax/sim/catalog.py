"""Name a scene, get a ready world state: the toy kitchen, a procedural room, or an ALFRED floor plan.

Specs: `toy`; `Kitchen:SEED`, `LivingRoom:SEED`, `Bedroom:SEED`, `Bathroom:SEED` (procedural
houses); `FloorPlanN` (ALFRED, set up as the first trajectory of that plan in `split` starts).
"""

from __future__ import annotations

from escape_jax.config import SimConfig

ROOM_TYPES = ("Kitchen", "LivingRoom", "Bedroom", "Bathroom")


def load_scene(spec: str, cfg: SimConfig, seed: int = 0, split: str = "train"):
    """(WorldState, SceneInfo) for a scene spec; unknown specs raise a ValueError."""
    if spec == "toy":
        from escape_jax.sim.toy import toy_state

        state, info, _ = toy_state(cfg, seed=seed)
        return state, info
    room, _, s = spec.partition(":")
    if room in ROOM_TYPES:
        from escape_jax.sim.procgen import generate_episode

        state, info, _task = generate_episode(room, int(s or seed), cfg)
        return state, info
    if spec.startswith("FloorPlan"):
        from escape_jax.alfred.data import load_trajectories
        from escape_jax.alfred.episode import setup_episode
        from escape_jax.alfred.scenes import build_scene

        trajs = [t for t in load_trajectories(split) if t["scene"]["floor_plan"] == spec]
        if not trajs:
            raise ValueError(f"no {split} trajectory in {spec}")
        scene, info = build_scene(spec, trajs, cfg=cfg)
        return setup_episode(scene, info, trajs[0], cfg), info
    raise ValueError(f"unknown scene {spec!r}: use toy, <RoomType>:<seed> with RoomType in "
                     f"{ROOM_TYPES}, or FloorPlanN")

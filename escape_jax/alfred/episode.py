"""One ALFRED episode on its floor plan: the scene with the episode's objects, and its start.

ALFRED restores a scene as reset(FloorPlanN) -> SetObjectToggles -> (dirty_and_empty) ->
SetObjectPoses(object_poses) -> TeleportFull(init_action). Here:
  * the movable objects are exactly the episode's `object_poses` entries, added to the floor
    plan's fixed part as boxes fitted per asset, so each episode's scene holds its own objects
    (an episode may move, add or duplicate them) and their objectIds are the ones the episode's
    plan uses (`Type|+x.xx|+y.yy|+z.zz` of the start position);
  * sliceable objects get `cfg.slices_per_object` slice slots (each as big as the whole,
    nested), the task's target type first, while the object capacity allows;
  * each object's parent is the receptacle whose surface holds it (`infer_parents`);
  * boxes start open (the experts put things into them without opening them);
  * `object_toggles` switch every object of the named type; `dirty_and_empty` makes the
    dirtyable objects dirty (THOR's empty-the-containers has no counterpart: there is no liquid);
  * the agent stands at init_action (x, z, rotation, horizon), the floor at y - 0.901.
"""

from __future__ import annotations

import numpy as np
import jax.numpy as jnp

from escape_jax import categories as cat
from escape_jax.alfred import sizes
from escape_jax.alfred.scenes import BINS, MOVABLE, PlanModel, _build, add_plan, asset_box
from escape_jax.config import SimConfig
from escape_jax.errors import UserError
from escape_jax.sim.builder import SceneBuilder, SceneInfo
from escape_jax.sim.state import WorldState, initial_state
from escape_jax.alfred.data import room_type

# THOR's CanBeDirty types among those ALFRED can clean.
DIRTYABLE = frozenset({"Bowl", "Cloth", "Cup", "Mug", "Pan", "Plate", "Pot"})
# Openables that THOR's scenes hold open at start (the experts put things in boxes unopened).
START_OPEN = frozenset({"Box"})


def _plan(info: SceneInfo) -> PlanModel:
    plan = info.extra.get("plan")
    if not isinstance(plan, PlanModel):
        raise ValueError(f"scene {info.name} was not built by escape_jax.alfred.scenes "
                         "(its SceneInfo has no extra['plan'])")
    return plan


def add_slices(sb: SceneBuilder, whole: int, n: int) -> list[int]:
    """Slice slots as big as their whole, nested 2 mm apart: the experts' boxes of a picked
    slice are about the size of the whole (a slice seen side on, or a half), and the outermost
    remaining slot is the one in view."""
    w = sb.objs[whole]
    piece = cat.SLICE_OF[w.type_name]
    lo = w.pos0 - np.array([w.half[0], 0.0, w.half[2]], np.float32)
    hi = w.pos0 + np.array([w.half[0], 2 * w.half[1], w.half[2]], np.float32)
    out = []
    for k in range(n):
        shrink = np.float32(0.002 * k)
        slo = lo + np.array([shrink, 0.0, shrink], np.float32)
        shi = hi - np.array([shrink, shrink, shrink], np.float32)
        i = sb.add_object(piece, slo, shi, object_id=f"{w.object_id}|{piece}_{k + 1}")
        sb.objs[i].slice_of = whole
        sb.add_box(i, slo, shi)
        out.append(i)
    return out


def episode_scene(info: SceneInfo, traj: dict, cfg: SimConfig):
    """(Scene, SceneInfo) of one episode: the plan's fixed part plus the episode's objects."""
    plan = _plan(info)
    fp = traj["scene"]["floor_plan"]
    if fp != plan.name:
        raise ValueError(f"trajectory {traj.get('task_id', '?')} is in {fp}, the scene is {plan.name}")
    sb = SceneBuilder(plan.name, seed=0, room_type=room_type(plan.name))
    add_plan(sb, plan)
    target = traj.get("pddl_params", {}).get("object_target", "")
    wholes = []
    for p in traj["scene"]["object_poses"]:
        name = p["objectName"]
        typ = name.rsplit("_", 1)[0]
        if typ not in cat.TYPE_ID:
            raise UserError(f"{fp}: object {name} has unknown type {typ!r}")
        lo, hi = asset_box(plan.assets, name, p["position"], p["rotation"]["y"])
        sink = plan.floor_y - lo[1]            # nothing below the floor
        if sink > 0:
            lo[1], hi[1] = lo[1] + sink, hi[1] + sink
        i = sb.add_block(typ, lo, hi, object_id=sizes.pose_key(typ, p["position"]))
        if typ in BINS and typ in cat.RECEPTACLES:     # bowls, pots, mugs: contents sit inside
            sb.objs[i].surf_lo = np.array([lo[0], lo[1] + 0.01, lo[2]], np.float32)
            sb.objs[i].surf_hi = np.array([hi[0], lo[1] + 0.01, hi[2]], np.float32)
        if typ in cat.SLICE_OF:
            wholes.append((typ != target, len(wholes), i))
    room = cfg.max_objects - len(sb.objs)
    for _, _, i in sorted(wholes):
        if room < cfg.slices_per_object:
            break
        add_slices(sb, i, cfg.slices_per_object)
        room -= cfg.slices_per_object
    scene, einfo = _build(sb, cfg)
    einfo.extra["plan"] = plan
    einfo.extra["task_id"] = traj.get("task_id", "")
    return scene, einfo


def infer_parents(scene, obj_pos: np.ndarray, active: np.ndarray) -> np.ndarray:
    """i32[O]: for each movable object, the receptacle whose surface holds its bottom centre
    (the closest surface below it; inside a container, anywhere up to its top), else -1."""
    tb = cat.type_tables()
    types = np.asarray(scene.obj_type)
    half = np.asarray(scene.obj_half)
    s_lo, s_hi = np.asarray(scene.surf_lo), np.asarray(scene.surf_hi)
    pos0 = np.asarray(scene.obj_pos0)
    valid = np.asarray(scene.obj_valid) & active
    recep = valid & tb["receptacle"][types]
    movable = valid & np.isin(types, [cat.TYPE_ID[t] for t in MOVABLE])
    shift = obj_pos - pos0                     # movable receptacles carry their surfaces
    lo = s_lo + shift
    hi = s_hi + shift
    top = pos0[:, 1] + 2 * half[:, 1] + shift[:, 1]
    bins = np.isin(types, [cat.TYPE_ID[t] for t in BINS])
    parents = np.full(len(types), -1, np.int32)
    tol = 0.05
    for o in np.flatnonzero(movable):
        x, y, z = obj_pos[o]
        ok = (recep & (np.arange(len(types)) != o)
              & (lo[:, 0] - tol <= x) & (x <= hi[:, 0] + tol)
              & (lo[:, 2] - tol <= z) & (z <= hi[:, 2] + tol)
              & (y >= lo[:, 1] - 0.07)
              & np.where(bins, y <= top + 0.02, y <= lo[:, 1] + 0.25))
        if ok.any():
            cand = np.flatnonzero(ok)
            parents[o] = cand[np.argmax(lo[cand, 1])]
    # a receptacle cannot sit in its own contents: break 2-cycles towards the lower one
    for o in np.flatnonzero(parents >= 0):
        p = parents[o]
        if parents[p] == o:
            parents[o if obj_pos[o, 1] < obj_pos[p, 1] else p] = -1
    return parents


def start_state(scene, einfo: SceneInfo, traj: dict) -> WorldState:
    """The episode's first world state in its own scene (see the module docstring)."""
    sc = traj["scene"]
    ia = sc["init_action"]
    state = initial_state(scene, [float(ia["x"]), float(ia["z"])],
                          int(round(ia["rotation"])) % 360, int(round(ia["horizon"])))
    obj_pos = np.asarray(scene.obj_pos0)
    active = np.asarray(state.obj_active)
    parents = infer_parents(scene, obj_pos, active)
    types = np.asarray(scene.obj_type)
    on = np.zeros(len(types), bool)
    for tog in sc.get("object_toggles") or []:
        typ = tog.get("objectType")
        if typ not in cat.TYPE_ID:
            raise UserError(f"object_toggles names unknown type {typ!r}")
        on = np.where(types == cat.TYPE_ID[typ], bool(tog.get("isOn", False)), on)
    dirty = np.zeros(len(types), bool)
    if sc.get("dirty_and_empty"):
        dirty = np.isin(types, [cat.TYPE_ID[t] for t in DIRTYABLE]) & np.asarray(scene.obj_valid)
    opened = np.isin(types, [cat.TYPE_ID[t] for t in START_OPEN]) & np.asarray(scene.obj_valid)
    return state.replace(obj_parent=jnp.asarray(parents), obj_on=jnp.asarray(on),
                         obj_dirty=jnp.asarray(dirty), obj_open=jnp.asarray(opened))


def setup_episode(scene, info: SceneInfo, traj: dict, cfg: SimConfig) -> WorldState:
    """The start `WorldState` of a trajectory's episode on the floor plan built by
    `scenes.build_scene` (`scene`, `info`). Its `state.scene` is the episode's own scene; use
    `setup_episode_info` to also get that scene's objectIds."""
    return setup_episode_info(scene, info, traj, cfg)[0]


def setup_episode_info(scene, info: SceneInfo, traj: dict, cfg: SimConfig):
    """(start WorldState, the episode scene's SceneInfo with its objectIds)."""
    del scene  # the fixed part is rebuilt from info.extra["plan"] together with the objects
    escene, einfo = episode_scene(info, traj, cfg)
    return start_state(escene, einfo, traj), einfo

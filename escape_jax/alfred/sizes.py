"""Object sizes from the expert's recorded 2D boxes: replayed poses, projection and a box fit.

Every expert interaction records the target's 2D box (`args.bbox`) in the 300x300 frame. With the
camera pose from replaying the navigation (alfred.md section 8) and the target's 3D anchor (the
position in its objectId), each box constrains the object's 3D extent and the offset of its
centre from the anchor (the anchor is a pivot, not a centre, for many assets). Fitting an
axis-aligned box to many such views gives per-instance and per-type sizes (`fit_boxes`);
`TYPE_SIZES` is the per-type table fitted on the train split (see `fit_type_table`).
"""

from __future__ import annotations

import functools
import json
import math
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import optax

from escape_jax import categories as cat, geometry
from escape_jax.config import CAMERA_HEIGHT, CELL, FOV_DEG
from escape_jax.sim.actions import AGENT_BODY_HEIGHT

SIZES_FILE = Path(__file__).resolve().parent.parent / "data" / "alfred" / "scenes" / "type_sizes.json"
AGENT_Y_TO_FLOOR = AGENT_BODY_HEIGHT   # init_action.y minus the floor height (alfred.md section 8)
IMAGE = 300                # ALFRED's frame side: the recorded boxes are in these pixels
# A recorded box names its first and last pixel; pixel j spans [j, j + 1) of the projection's
# pixel-edge coordinates (the renderer samples it at j + 0.5), so its far edges are one further.
FAR_EDGES = np.array([0.0, 0.0, 1.0, 1.0], np.float32)
NAV = ("MoveAhead", "RotateLeft", "RotateRight", "LookUp", "LookDown")


# -- replayed poses ------------------------------------------------------------------------
def expert_poses(traj: dict) -> list[tuple[float, float, int, int]]:
    """(x, z, yaw, horizon) *before* each expert low action, navigation replayed kinematically
    (THOR executes the expert's moves with forceAction, so every move succeeds)."""
    ia = traj["scene"]["init_action"]
    x, z = float(ia["x"]), float(ia["z"])
    yaw, hor = int(round(ia["rotation"])) % 360, int(round(ia["horizon"]))
    out = []
    for low in traj["plan"]["low_actions"]:
        out.append((round(x / CELL) * CELL, round(z / CELL) * CELL, yaw, hor))
        a = low["api_action"]["action"]
        if a == "MoveAhead":
            x += CELL * math.sin(math.radians(yaw))
            z += CELL * math.cos(math.radians(yaw))
        elif a == "RotateLeft":
            yaw = (yaw - 90) % 360
        elif a == "RotateRight":
            yaw = (yaw + 90) % 360
        elif a == "LookUp":
            hor -= 15
        elif a == "LookDown":
            hor += 15
    return out


def floor_height(traj: dict) -> float:
    return float(traj["scene"]["init_action"]["y"]) - AGENT_Y_TO_FLOOR


def id_type(object_id: str) -> str:
    """The type an objectId names: the last field for basins and slices, else the first."""
    parts = object_id.split("|")
    if len(parts) > 4:
        return parts[4].split("_")[0]
    return parts[0]


def id_pos(object_id: str) -> np.ndarray:
    parts = object_id.split("|")
    return np.array([float(v) for v in parts[1:4]], np.float32)


def pose_key(type_name: str, pos: dict | np.ndarray) -> str:
    """The objectId ALFRED gives an object of `type_name` at `pos` (2 decimals, signed)."""
    p = [pos["x"], pos["y"], pos["z"]] if isinstance(pos, dict) else list(pos)
    return f"{type_name}|{p[0]:+06.2f}|{p[1]:+06.2f}|{p[2]:+06.2f}"


def object_names(traj: dict) -> dict[str, tuple[str, float]]:
    """objectId -> (objectName, rotation y) for the episode's pickupables at their start poses."""
    out = {}
    for p in traj["scene"]["object_poses"]:
        name = p["objectName"]
        typ = name.rsplit("_", 1)[0]
        out[pose_key(typ, p["position"])] = (name, float(p["rotation"]["y"]))
    return out


def interactions(traj: dict) -> list[dict]:
    """The expert's interactions with their camera pose, target and recorded box.

    `fresh` is True while the target still sits where its objectId says (it has not been picked
    up, nor carried inside something picked up, earlier in the episode), i.e. when the anchor is
    known. `is_open` is the target's open state at that moment.
    """
    names = object_names(traj)
    floor = floor_height(traj)
    moved: set[str] = set()
    opened: set[str] = set()
    inside: dict[str, set[str]] = {}
    held = None
    out = []
    for (x, z, yaw, hor), low in zip(expert_poses(traj), traj["plan"]["low_actions"]):
        api = low["api_action"]
        act = api["action"]
        if act in NAV:
            continue
        target = api["receptacleObjectId"] if act == "PutObject" else api["objectId"]
        bbox = low["discrete_action"].get("args", {}).get("bbox")
        asset = names.get(target)
        if bbox is not None and len(bbox) == 4:
            out.append(dict(
                action=act, target=target, type=id_type(target), pos=id_pos(target),
                cam=np.array([x, floor + 0.0, z], np.float32), yaw=yaw, horizon=hor,
                bbox=np.asarray(bbox, np.float32), fresh=target not in moved and "Sliced" not in target,
                asset=asset[0] if asset else None, rot=asset[1] if asset else 0.0,
                is_open=target in opened, floor=floor))
        if act == "PickupObject":
            held = api["objectId"]
            moved.add(held)
            moved.update(inside.get(held, ()))
        elif act == "PutObject":
            if held is not None:
                inside.setdefault(target, set()).add(held)
            held = None
        elif act == "OpenObject":
            opened.add(target)
        elif act == "CloseObject":
            opened.discard(target)
    return out


# -- projection ----------------------------------------------------------------------------
def _soft_clip(x, lo, hi, sharp):
    if sharp is None:
        return jnp.clip(x, lo, hi)
    return lo + jax.nn.softplus(sharp * (x - lo)) / sharp - jax.nn.softplus(sharp * (x - hi)) / sharp


def project_box(lo, hi, cam, yaw, hor, camera_height=CAMERA_HEIGHT, fov_deg=FOV_DEG, image=IMAGE,
                sharp=None):
    """2D box [x1, y1, x2, y2] (pixel-edge coordinates: a recorded box plus FAR_EDGES) of world
    boxes [lo, hi] seen from cameras at floor position `cam` (x, floor_y, z). Batched over
    leading axes. Corners behind the camera are pushed onto a near plane on their own side,
    which over-estimates a box that wraps round the camera; fine for a fit. `sharp` softens
    the image-border clip for gradients."""
    corners = jnp.stack([jnp.stack([jnp.where(i & 1, hi[..., 0], lo[..., 0]),
                                    jnp.where(i & 2, hi[..., 1], lo[..., 1]),
                                    jnp.where(i & 4, hi[..., 2], lo[..., 2])], -1)
                         for i in range(8)], -2)                       # [...,8,3]
    eye = cam + jnp.stack([jnp.zeros_like(cam[..., 0]), jnp.full_like(cam[..., 0], camera_height),
                           jnp.zeros_like(cam[..., 0])], -1)
    axes = geometry.camera_axes(yaw, hor)[..., None, :, :]
    c = geometry.camera_coords(corners - eye[..., None, :], axes)
    uv = geometry.to_pixels(c, image, fov_deg, near=0.05)
    u, v = uv[..., 0], uv[..., 1]
    box = jnp.stack([u.min(-1), v.min(-1), u.max(-1), v.max(-1)], -1)
    return _soft_clip(box, 0.0, float(image), sharp)


def box_iou(a, b):
    """IoU of [x1, y1, x2, y2] boxes (inclusive pixel corners, as ALFRED records them)."""
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    ix = np.clip(np.minimum(a[..., 2], b[..., 2]) - np.maximum(a[..., 0], b[..., 0]) + 1, 0, None)
    iy = np.clip(np.minimum(a[..., 3], b[..., 3]) - np.maximum(a[..., 1], b[..., 1]) + 1, 0, None)
    inter = ix * iy
    area = lambda r: (r[..., 2] - r[..., 0] + 1) * (r[..., 3] - r[..., 1] + 1)  # noqa: E731
    return inter / np.maximum(area(a) + area(b) - inter, 1e-9)


# -- fitting -------------------------------------------------------------------------------
def _rot_half(half, rot_deg):
    """Half extents of the world AABB of a box with local half extents `half` turned by rot."""
    r = jnp.radians(rot_deg)
    c, s = jnp.abs(jnp.cos(r)), jnp.abs(jnp.sin(r))
    return jnp.stack([c * half[..., 0] + s * half[..., 2], half[..., 1],
                      s * half[..., 0] + c * half[..., 2]], -1)


def _rot_vec(off, rot_deg):
    r = jnp.radians(rot_deg)
    c, s = jnp.cos(r), jnp.sin(r)
    return jnp.stack([c * off[..., 0] + s * off[..., 2], off[..., 1], -s * off[..., 0] + c * off[..., 2]], -1)


def world_box(pos, half, off, rot):
    """World AABB of an object anchored at `pos` with local half extents/offset, turned by rot."""
    centre = pos + _rot_vec(off, rot)
    h = _rot_half(half, rot)
    return centre - h, centre + h


@functools.partial(jax.jit, static_argnames=("n_keys", "steps"))
def _fit(idx, pos, rot, cam, yaw, hor, bbox, weight, prior_half, prior_off, prior_w,
         *, n_keys, steps):
    """Adam on per-key (log half, offset) minimising a smooth-L1 box error plus a prior."""
    params = {"log_half": jnp.log(prior_half), "off": prior_off}

    def loss_fn(p):
        half = jnp.exp(p["log_half"])[idx]
        lo, hi = world_box(pos, half, p["off"][idx], rot)
        pred = project_box(lo, hi, cam, yaw, hor, sharp=0.2)
        # smooth L1 in image fractions: quadratic within 2% of the image, then linear
        err = optax.losses.huber_loss(pred / IMAGE, (bbox + FAR_EDGES) / IMAGE, delta=0.02) / 0.02
        total = jnp.maximum(jnp.sum(weight), 1.0)
        data = jnp.sum(weight[:, None] * err) / total
        # each key's prior counts as much as its share of the data: a key seen from few poses
        # cannot slide along the viewing rays (size and distance trade off in one view)
        share = jax.ops.segment_sum(weight, idx, num_segments=n_keys) / total
        dev = jnp.sum((p["log_half"] - jnp.log(prior_half)) ** 2
                      + ((p["off"] - prior_off) / 0.3) ** 2, -1)
        return data + 0.05 * jnp.sum(prior_w * share * dev)

    tx = optax.adam(0.03)

    def step(carry, _):
        p, opt = carry
        updates, opt = tx.update(jax.grad(loss_fn)(p), opt, p)
        p = optax.apply_updates(p, updates)
        p = {"log_half": jnp.clip(p["log_half"], jnp.log(0.005), jnp.log(4.0)),
             "off": jnp.clip(p["off"], -2.0, 2.0)}
        return (p, opt), None

    (params, _), _ = jax.lax.scan(step, (params, tx.init(params)), None, length=steps)
    return jnp.exp(params["log_half"]), params["off"]


def fit_boxes(samples: list[dict], keys: list[str], prior: dict[str, tuple], *,
              steps: int = 300, prior_weight: float | dict = 1.0) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Fit a box (local half extents, local centre offset) per key to the samples that name it.

    `samples` have key, pos, rot, cam, yaw, horizon, bbox; `prior[key] = (half, off)` starts and
    regularises the fit. Returns key -> (half, off). Deterministic (no randomness; fixed steps).
    """
    if not samples:
        return {}
    kidx = {k: i for i, k in enumerate(keys)}
    n = len(samples)
    pad = 1 << max(6, (n - 1).bit_length())      # bucket sizes: few recompiles
    kpad = 1 << max(4, (len(keys) - 1).bit_length())

    def col(name, dtype, shape=()):
        arr = np.zeros((pad,) + shape, dtype)
        arr[:n] = np.asarray([s[name] for s in samples], dtype)
        return arr

    idx = np.zeros(pad, np.int32)
    idx[:n] = [kidx[s["key"]] for s in samples]
    weight = np.zeros(pad, np.float32)
    weight[:n] = 1.0
    ph = np.full((kpad, 3), 0.1, np.float32)
    po = np.zeros((kpad, 3), np.float32)
    for k, i in kidx.items():
        ph[i], po[i] = prior[k]
    pw = np.zeros(kpad, np.float32)
    for k, i in kidx.items():
        pw[i] = prior_weight[k] if isinstance(prior_weight, dict) else prior_weight
    half, off = _fit(jnp.asarray(idx), jnp.asarray(col("pos", np.float32, (3,))),
                     jnp.asarray(col("rot", np.float32)), jnp.asarray(col("cam", np.float32, (3,))),
                     jnp.asarray(col("yaw", np.float32)), jnp.asarray(col("horizon", np.float32)),
                     jnp.asarray(col("bbox", np.float32, (4,))), jnp.asarray(weight),
                     jnp.asarray(ph), jnp.asarray(po), jnp.asarray(pw),
                     n_keys=kpad, steps=steps)
    half, off = np.asarray(half), np.asarray(off)
    return {k: (half[i], off[i]) for k, i in kidx.items()}


# -- the per-type table --------------------------------------------------------------------
DEFAULT_HALF = 0.08   # metres; any type the table does not know


@functools.lru_cache(maxsize=None)
def type_sizes(path: str | None = None) -> dict[str, dict]:
    """The committed per-type table {type: {"half": [x,y,z], "off": [x,y,z], "n": count}}."""
    f = Path(path) if path else SIZES_FILE
    if not f.exists():
        return {}
    return json.loads(f.read_text())["types"]


def type_prior(type_name: str) -> tuple[np.ndarray, np.ndarray]:
    t = type_sizes().get(type_name)
    if t is None:
        return np.full(3, DEFAULT_HALF, np.float32), np.zeros(3, np.float32)
    return np.asarray(t["half"], np.float32), np.asarray(t["off"], np.float32)


def is_fixed(type_name: str) -> bool:
    """Furniture and fixtures: never picked up, their objectId position never changes."""
    return type_name not in cat.PICKUPABLE


def usable(s: dict) -> bool:
    """Whether an interaction's box tells the target's size: its anchor is known and (for an
    openable) it is closed, so no swung door is in the box."""
    if not s["fresh"]:
        return False
    if s["type"] in cat.OPENABLE and s["is_open"]:
        return False
    return True


def instance_samples(trajs: list[dict], *, fixed_key=lambda t, s: s["target"],
                     pick_key=lambda t, s: s["asset"]) -> list[dict]:
    """Usable interactions keyed per instance: fixed objects by objectId (world frame, rot 0),
    pickupables by asset name (objectName, local frame turned by its rotation)."""
    out = []
    for t in trajs:
        for s in interactions(t):
            if not usable(s):
                continue
            if is_fixed(s["type"]):
                out.append(dict(s, key=fixed_key(t, s), rot=0.0))
            elif s["asset"] is not None:
                out.append(dict(s, key=pick_key(t, s)))
    return out


def fit_type_table(trajs: list[dict], steps: int = 400) -> dict:
    """The per-type size table from many trajectories (train): pickupables fitted jointly per
    type in their local frame; fixed objects fitted per instance in the world frame, then
    summarised per type as (long, vertical, short) half extents and the median centre offset
    (horizontal offsets are made orientation-free by keeping only the vertical one)."""
    samples = instance_samples(trajs, fixed_key=lambda t, s: t["scene"]["floor_plan"] + "/" + s["target"],
                               pick_key=lambda t, s: "T:" + s["type"])
    keys = sorted({s["key"] for s in samples})
    anchor_y = {s["key"]: float(s["pos"][1] - s["floor"]) for s in samples}
    prior = {}
    for k in keys:
        if k.startswith("T:"):
            prior[k] = (np.full(3, 0.08, np.float32), np.zeros(3, np.float32))
        else:                                # furniture: on the floor, pivot low
            prior[k] = (np.full(3, 0.3, np.float32), np.zeros(3, np.float32))
            if anchor_y[k] < 0.15:
                prior[k] = (np.array([0.3, 0.5, 0.3], np.float32), np.array([0, 0.5, 0], np.float32))
    fits = fit_boxes(samples, keys, prior, steps=steps, prior_weight=0.05)
    count: dict[str, int] = {}
    for s in samples:
        count[s["key"]] = count.get(s["key"], 0) + 1
    table: dict[str, dict] = {}
    per_type: dict[str, list] = {}
    for k, (half, off) in fits.items():
        if k.startswith("T:"):
            typ = k[2:]
            table[typ] = {"half": [round(float(v), 4) for v in half],
                          "off": [round(float(v), 4) for v in off], "n": count[k], "frame": "local"}
        else:
            typ = id_type(k.split("/", 1)[1])
            per_type.setdefault(typ, []).append((half, off, count[k]))
    for typ, rows in per_type.items():
        h = np.array([r[0] for r in rows])
        o = np.array([r[1] for r in rows])
        long_ = np.median(np.maximum(h[:, 0], h[:, 2]))
        short = np.median(np.minimum(h[:, 0], h[:, 2]))
        table[typ] = {"half": [round(float(long_), 4), round(float(np.median(h[:, 1])), 4),
                               round(float(short), 4)],
                      "off": [0.0, round(float(np.median(o[:, 1])), 4), 0.0],
                      "n": int(sum(r[2] for r in rows)), "instances": len(rows), "frame": "front"}
    return table


def write_type_table(table: dict, path: Path = SIZES_FILE, source: str = "") -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    doc = {"about": ("Per-type box sizes (half extents, metres) and centre offsets from the "
                     "objectId anchor, fitted to the expert interactions' recorded 2D boxes "
                     "(escape_jax.alfred.sizes.fit_type_table). 'local': pickupables, in the "
                     "object's own frame (turned by its rotation.y). 'front': furniture, half "
                     "extents as (along the front, vertical, depth); offset vertical only. "
                     + source),
           "types": dict(sorted(table.items()))}
    path.write_text(json.dumps(doc, indent=1) + "\n")
    type_sizes.cache_clear()

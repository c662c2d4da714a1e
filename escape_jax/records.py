"""A dataset of expert trajectories: record, write, read, and load fixed-length windows.

One trajectory is one compressed `.npz` file holding the scene, the world state's changing
fields at every step (so any frame can be re-rendered deterministically, at any resolution),
the agent's poses, actions, targets, success flags, subgoals, monitor labels, and the map label
as a sparse list of the (cell, class) entries first observed at each step. `index.jsonl` lists
the files with their metadata. Frames are never stored: `windows` renders them on the fly with
the jitted, vmapped renderer, which reproduces them bit for bit. Records are data, not
training: `train` writes and learns from them, `eval` scores models on them.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import zipfile
from pathlib import Path
from typing import Iterator

import jax
import jax.numpy as jnp
import numpy as np

from escape_jax import categories as cat
from escape_jax.config import CELL, SimConfig
from escape_jax.errors import UserError
from escape_jax.progress import Progress
from escape_jax.sim import actions as act
from escape_jax.sim import labels as lab
from escape_jax.sim.state import Scene, WorldState, no_shelves

MONITOR_KEY = "manipulable"  # the file key of the monitor labels (sim.labels.monitor_label)
_ARRAYS = ("action", "target", "success", "subgoal", "map_new", "map_offsets")  # + MONITOR_KEY

_DYNAMIC = [f.name for f in dataclasses.fields(WorldState) if f.name != "scene"]
_SCENE = [f.name for f in dataclasses.fields(Scene)]


@dataclasses.dataclass
class Record:
    """One recorded trajectory (host arrays). T actions, T + 1 frames."""

    meta: dict
    scene: dict            # Scene field -> array
    dynamic: dict          # WorldState field (not scene) -> array [T+1, ...]
    action: np.ndarray     # i32[T]
    target: np.ndarray     # i32[T]  object acted on (-1 for navigation)
    success: np.ndarray    # bool[T]
    subgoal: np.ndarray    # i32[T+1, 2] (interaction action id, target class) of the current subgoal
    monitor: np.ndarray    # bool[T+1, 87] manipulable classes in range (sim.labels.monitor_label)
    map_new: np.ndarray    # i32[K] flat (cell * 87 + class) entries, in order of first sight
    map_offsets: np.ndarray  # i32[T+2] map_new[offsets[t]:offsets[t+1]] first seen at frame t

    @property
    def length(self) -> int:
        return int(self.action.shape[0])

    def state(self, t: int) -> WorldState:
        scene = Scene(**{k: jnp.asarray(v) for k, v in self.scene.items()})
        return WorldState(scene=scene, **{k: jnp.asarray(v[t]) for k, v in self.dynamic.items()})

    def map_label(self, t: int, grid: int) -> np.ndarray:
        """bool[G,G,87]: the cumulative map label at frame t (Floor rule applied)."""
        flat = np.zeros(grid * grid * cat.NUM_CLASSES, bool)
        flat[self.map_new[: self.map_offsets[t + 1]]] = True
        m = flat.reshape(grid, grid, cat.NUM_CLASSES)
        others = m.copy()
        others[..., cat.FLOOR_CLASS] = False
        m[..., cat.FLOOR_CLASS] &= ~others.any(-1)
        return m

    def head(self, frames: int) -> "Record":
        """The record of its first `frames` frames (`frames - 1` actions): a fixed window
        saved as a dataset of its own (experiments/memory_learnability.py)."""
        if not 1 <= frames <= self.length + 1:
            raise UserError(f"a record of {self.length + 1} frames has no first {frames}")
        t = frames - 1
        cut = lambda x: x[:t]                       # noqa: E731  (per action)
        keep = lambda x: x[:frames]                 # noqa: E731  (per frame)
        return Record(meta=dict(self.meta), scene=self.scene,
                      dynamic={k: keep(v) for k, v in self.dynamic.items()},
                      action=cut(self.action), target=cut(self.target),
                      success=cut(self.success), subgoal=keep(self.subgoal),
                      monitor=keep(self.monitor),
                      map_new=self.map_new[: self.map_offsets[frames]],
                      map_offsets=self.map_offsets[: frames + 1])


@functools.lru_cache(maxsize=8)
def _frame_labellers(cfg: SimConfig, cell: float):
    """Jitted (map update, monitor label) of a config, compiled once per process rather than
    once per recorded trajectory."""
    upd = jax.jit(lambda m, f, s, origin: lab.update_map(m, f.semantic, f.instance, f.depth, s,
                                                          origin, cfg, cell))
    mon = jax.jit(lambda s, inst: lab.monitor_label(s, inst, cfg))
    return upd, mon


def record_trajectory(env, state: WorldState, steps, meta: dict, grid: int = 100,
                      cell: float = CELL) -> Record:
    """Execute `steps` = [(action_id, target_obj, subgoal_action, subgoal_class), ...] with true
    masks from `state`, collecting labels at every frame. Stops early when the episode ends."""
    cfg: SimConfig = env.cfg
    origin = state.agent_xz
    map_update, mon = _frame_labellers(cfg, cell)
    upd = lambda m, f, s: map_update(m, f, s, origin)
    state, frame = env.reset(state)
    seen = jnp.zeros((grid, grid, cat.NUM_CLASSES), bool)
    dyn = {k: [] for k in _DYNAMIC}
    acts, tgts, oks, subs, mons, new, offsets = [], [], [], [], [], [], [0]

    def observe(st, fr, sub):
        nonlocal seen
        for k in _DYNAMIC:
            dyn[k].append(np.asarray(getattr(st, k)))
        before = np.asarray(seen)
        seen = upd(seen, fr, st)
        raw = np.asarray(seen) & ~before
        new.extend(np.flatnonzero(raw.reshape(-1)).tolist())
        offsets.append(len(new))
        subs.append(sub)
        mons.append(np.asarray(mon(st, fr.instance)))

    for a, target, sub_a, sub_c in steps:
        observe(state, frame, (sub_a, sub_c))
        mask = np.asarray(frame.instance) == target if target >= 0 else None
        state, frame, info = env.step(state, frame, int(a), mask)
        acts.append(a), tgts.append(target), oks.append(info.success)
        if info.done:
            break
    last = subs[-1] if subs else (act.Action.STOP, cat.OTHER_CLASS)
    observe(state, frame, last)
    return Record(
        meta=dict(meta), scene={k: np.asarray(getattr(state.scene, k)) for k in _SCENE},
        dynamic={k: np.stack(v) for k, v in dyn.items()},
        action=np.asarray(acts, np.int32), target=np.asarray(tgts, np.int32),
        success=np.asarray(oks, bool), subgoal=np.asarray(subs, np.int32).reshape(-1, 2),
        monitor=np.stack(mons), map_new=np.asarray(new, np.int32),
        map_offsets=np.asarray(offsets, np.int32),
    )


# -- writing and reading -------------------------------------------------------------------
def write_records(root: str | Path, records, total: int | None = None) -> Path:
    """Write records to `root/NNNNNN.npz` and `root/index.jsonl`, with a progress bar."""
    root = Path(root)
    root.mkdir(parents=True, exist_ok=True)
    index = root / "index.jsonl"
    start = sum(1 for _ in index.open()) if index.exists() else 0
    with index.open("a") as idx, Progress(total, "writing trajectories") as bar:
        for i, rec in enumerate(records, start):
            name = f"{i:06d}.npz"
            arrays = {f"scene.{k}": v for k, v in rec.scene.items()}
            arrays.update({f"dyn.{k}": v for k, v in rec.dynamic.items()})
            arrays.update({k: getattr(rec, k) for k in _ARRAYS}, **{MONITOR_KEY: rec.monitor})
            np.savez_compressed(root / name, meta=np.asarray(json.dumps(rec.meta)), **arrays)
            idx.write(json.dumps({"file": name, "length": rec.length, **rec.meta}) + "\n")
            idx.flush()  # an interrupted writer leaves a consistent index
            bar.update(1, steps=rec.length)
    return root


def read_record(path: str | Path) -> Record:
    """Load one trajectory file; a truncated or foreign file gives a clear error. Records
    written before scenes had shelves (`Scene.shelf_y`) read as scenes without any."""
    path = Path(path)
    try:
        z = np.load(path, allow_pickle=False)
        meta = json.loads(str(z["meta"]))
        scene = {k: z[f"scene.{k}"] for k in _SCENE if k != "shelf_y"}
        scene["shelf_y"] = (z["scene.shelf_y"] if "scene.shelf_y" in z.files else
                            no_shelves(len(scene["obj_type"])))
        dynamic = {k: z[f"dyn.{k}"] for k in _DYNAMIC}
        old_labels = MONITOR_KEY not in z.files and "monitor" in z.files
        rest = {} if old_labels else {k: z[k] for k in _ARRAYS + (MONITOR_KEY,)}
    except (OSError, KeyError, ValueError, zipfile.BadZipFile, EOFError) as e:
        raise UserError(f"{path}: not a readable trajectory record ({e})") from None
    if old_labels:
        raise UserError(f"{path}: its monitor labels are of the old kind (the current "
                         f"subgoal's action, before 2026-12-15); re-collect the dataset with "
                         f"`escape alfred collect`")
    rest["monitor"] = rest.pop(MONITOR_KEY)
    return Record(meta=meta, scene=scene, dynamic=dynamic, **rest)


class TrajectoryDataset:
    """The trajectories under a folder written by `write_records`."""

    def __init__(self, root: str | Path):
        self.root = Path(root)
        index = self.root / "index.jsonl"
        if not index.exists():
            raise FileNotFoundError(f"{self.root}: no index.jsonl (not a trajectory dataset)")
        self.entries = [json.loads(line) for line in index.open() if line.strip()]

    def __len__(self) -> int:
        return len(self.entries)

    def __getitem__(self, i: int) -> Record:
        return read_record(self.root / self.entries[i]["file"])

    def windows(self, length: int, batch: int, seed: int, cfg: SimConfig, grid: int = 100,
                epochs: int | None = 1) -> Iterator[dict]:
        """Batches of `length` consecutive frames (re-rendered at `cfg.resolution`).

        Yields dicts of arrays with a leading [batch, length] shape: rgb, semantic, instance,
        depth, pose (x, z, yaw, horizon relative to the trajectory's start), map_label,
        monitor, subgoal. Window starts are drawn uniformly with `seed`; trajectories shorter
        than `length` are skipped.
        """
        from escape_jax.sim.render import render_state

        render = jax.jit(jax.vmap(lambda s: render_state(s, cfg)))
        usable = self.usable(length)
        rng = np.random.default_rng(seed)
        epoch = 0
        while epochs is None or epoch < epochs:
            order = rng.permutation(usable)
            for b in range(0, len(order) - batch + 1, batch):
                items = []
                for i in order[b:b + batch]:
                    rec = self[int(i)]
                    t0 = int(rng.integers(0, rec.length + 2 - length))
                    items.append((rec, t0))
                yield self.window_arrays(items, length, grid, render)
            epoch += 1

    def usable(self, length: int) -> np.ndarray:
        """Indices of the trajectories with at least `length` frames."""
        idx = np.array([i for i, e in enumerate(self.entries) if e["length"] + 1 >= length], int)
        if not len(idx):
            raise UserError(f"no trajectory in {self.root} has {length} frames")
        return idx

    @staticmethod
    def window_arrays(items, length, grid, render, labeller=None, maps: bool = True,
                      shifts=None) -> dict:
        """Arrays of windows [(record, first frame), ...], frames rendered by `render`.

        The map label is the trajectory's cumulative one (everything seen since its first
        frame) unless `labeller` (see `window_labeller`) is given: then it holds what the
        window itself has seen since its own first frame, which is all a memory that starts
        empty at the window's start can know. A window reaching past its trajectory's last
        frame repeats that frame, so callers can keep one fixed (compiled) length.
        `shifts` f32[B, 2] (metres; needs `labeller`) moves each window's grid origin off its
        start: poses are relative to the moved origin and the label is lifted into the moved
        grid, so only the frames and poses say where things lie relative to the cells.
        """
        if shifts is not None and (labeller is None or not maps):
            raise ValueError("shifted windows need a labeller (their labels are re-lifted)")
        shifts = np.zeros((len(items), 2), np.float32) if shifts is None else np.asarray(shifts)
        states, poses, labels, mons, subs = [], [], [], [], []
        for (rec, t0), shift in zip(items, shifts):
            start = rec.dynamic["agent_xz"][0] + shift
            frames = np.minimum(np.arange(t0, t0 + length), rec.length)
            for t in frames:
                states.append(rec.state(t))
                xz = rec.dynamic["agent_xz"][t] - start
                poses.append([xz[0], xz[1], rec.dynamic["yaw"][t], rec.dynamic["horizon"][t]])
                if maps and labeller is None:
                    labels.append(rec.map_label(t, grid))
            mons.append(rec.monitor[frames])
            subs.append(rec.subgoal[frames])
        stacked = jax.tree.map(lambda *x: jnp.stack(x), *states)
        fr = render(stacked)
        b = len(items)
        shape = lambda x: np.asarray(x).reshape((b, length) + np.shape(x)[1:])  # noqa: E731
        out = {"rgb": shape(fr.rgb), "semantic": shape(fr.semantic),
               "instance": shape(fr.instance), "depth": shape(fr.depth),
               "pose": shape(np.asarray(poses, np.float32)),
               "monitor": np.stack(mons), "subgoal": np.stack(subs)}
        if maps and labeller is not None:
            origin = np.stack([rec.dynamic["agent_xz"][0] for rec, _ in items]) + shifts
            per_window = lambda x: x.reshape((b, length) + x.shape[1:])  # noqa: E731
            out["map_label"] = np.asarray(labeller(jax.tree.map(per_window, stacked),
                                                   jax.tree.map(per_window, fr), jnp.asarray(origin)))
        elif maps:
            out["map_label"] = shape(np.stack(labels))
        return out


@functools.lru_cache(maxsize=8)
def batched_renderer(sim: SimConfig):
    """The jitted, vmapped renderer for a simulator config, compiled once per process."""
    from escape_jax.sim.render import render_state

    return jax.jit(jax.vmap(lambda s: render_state(s, sim)))


@functools.lru_cache(maxsize=8)
def window_labeller(sim: SimConfig, grid: int, cell: float = CELL):
    """Jitted (states [B, T], frames [B, T], origins f32[B, 2]) -> bool[B, T, G, G, 87]: the
    map label of each window's frames counted from the window's first frame."""
    def one(states, frames, origin):
        def body(m, x):
            st, fr = x
            m = lab.update_map(m, fr.semantic, fr.instance, fr.depth, st, origin, sim, cell)
            return m, m

        return jax.lax.scan(body, jnp.zeros((grid, grid, cat.NUM_CLASSES), bool),
                            (states, frames))[1]

    return jax.jit(jax.vmap(one))

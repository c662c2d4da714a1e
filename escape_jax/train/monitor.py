"""Train the reactive local monitor on the monitor labels of expert frames (BCE, 87 logits).

Inputs per frame: the RGB frame (re-rendered at `image_size`) and the egocentric crop of the
semantic map around the agent. With `map_source="predicted"` (the default, the paper's input)
the crop comes from the map a trained perception model predicts, scanning each trajectory
from its first frame as an episode would; the crops of the first `crop_trajectories`
trajectories (at most `crop_frames` frames each) are computed once before training
(`predicted_crops`), and batches draw frames among them. `map_source="label"` crops the
cumulative map label instead (an upper bound on what perception can give the monitor).
"""

from __future__ import annotations

import dataclasses
import functools
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
import optax
from flax import struct

from escape_jax import geometry, mapping
from escape_jax.config import CELL, SimConfig
from escape_jax.model.config import MappingConfig
from escape_jax.model.esm import normalise_frame
from escape_jax.model.monitor import Monitor, egocentric_crop
from escape_jax.progress import Progress
from escape_jax.records import TrajectoryDataset, batched_renderer
from escape_jax.train.config import MonitorTrainConfig
from escape_jax.train.loop import fit
from escape_jax.train.optim import make_optimizer
from escape_jax.train.perception import weighted_bce


@struct.dataclass
class MonitorState:
    step: jax.Array
    params: Any
    opt_state: Any


def agent_crop(grid_map, pose, size: int, cell: float = CELL):
    """f32[size, size, K]: the egocentric crop of a map (bool or probabilities) around the agent;
    pose (x, z, yaw, horizon) is relative to the map's centre."""
    agent = geometry.cell_index(pose[:2], grid_map.shape[0], cell, jnp.zeros(2))
    return egocentric_crop(grid_map.astype(jnp.float32), agent, pose[2], size)


@functools.lru_cache(maxsize=8)
def label_crops(size: int, cell: float = CELL):
    """Jitted (map_label [B, G, G, 87], pose [B, 4]) -> f32[B, size, size, 87]."""
    return jax.jit(jax.vmap(lambda m, p: agent_crop(m, p, size, cell)))


@functools.lru_cache(maxsize=8)
def crop_scan(mcfg: MappingConfig, size: int):
    """Jitted (params, rgb [T], pose [T]) -> f32[T, size, size, 87]: after each frame, the crop
    around the agent of the map the perception predicts (sigmoid of its logits)."""
    def run(params, rgb, pose):
        def body(mem, x):
            frame, p = x
            mem, out = mapping.mapping_step(params, mem, mapping.Observation(rgb=frame, pose=p))
            return mem, agent_crop(jax.nn.sigmoid(out.map_logits), p, size, mcfg.cell)

        return jax.lax.scan(body, mapping.init_memory(params, mcfg, (0.0, 0.0)), (rgb, pose))[1]

    return jax.jit(run)


def predicted_crops(ds: TrajectoryDataset, params, mcfg: MappingConfig, size: int,
                    trajectories: int, frames: int, quiet: bool = True):
    """([(trajectory, frame), ...], u8[N, size, size, 87] probabilities x 255) for the first
    `frames` frames of the first `trajectories` trajectories of `ds`."""
    render = batched_renderer(SimConfig.default(resolution=mcfg.image_size))
    scan = crop_scan(mcfg, size)
    items, crops = [], []
    n = min(trajectories, len(ds))
    with Progress(n, "predicted map crops", quiet=quiet) as bar:
        for i in range(n):
            rec = ds[i]
            t = min(frames, rec.length + 1)
            w = ds.window_arrays([(rec, 0)], frames, mcfg.grid_size, render, maps=False)
            c = np.asarray(scan(params, w["rgb"][0], w["pose"][0]))[:t]
            crops.append(np.round(c * 255).astype(np.uint8))
            items += [(i, k) for k in range(t)]
            bar.update(1)
    return items, np.concatenate(crops)


@functools.lru_cache(maxsize=8)
def compiled_monitor(cfg: MonitorTrainConfig):
    model = Monitor(width=cfg.width)
    tx = make_optimizer(cfg.lr, cfg.steps, cfg.warmup, cfg.weight_decay, cfg.clip)

    def logits_fn(params, batch):
        """batch: rgb u8[B, S, S, 3], crop f32[B, c, c, 87] -> logits f32[B, 87]."""
        x = jax.vmap(lambda r: normalise_frame(r, cfg.image_size))(batch["rgb"])
        return model.apply(params, x, batch["crop"])

    def step(state: MonitorState, batch):
        def loss_fn(params):
            return weighted_bce(logits_fn(params, batch), batch["monitor"], cfg.pos_weight)

        loss, grads = jax.value_and_grad(loss_fn)(state.params)
        updates, opt = tx.update(grads, state.opt_state, state.params)
        return MonitorState(state.step + 1, optax.apply_updates(state.params, updates), opt), {
            "loss": loss, "grad_norm": optax.tree.norm(grads)}

    def init(seed):
        s, c = cfg.image_size, cfg.crop
        params = model.init(jax.random.key(seed), jnp.zeros((1, s, s, 3)), jnp.zeros((1, c, c, 87)))
        return MonitorState(jnp.int32(0), params, tx.init(params))

    return jax.jit(step, donate_argnums=(0,)), jax.jit(logits_fn), init


def frames_at(ds: TrajectoryDataset, step: int, cfg: MonitorTrainConfig, grid: int, render,
              seed: int, pool=None) -> dict:
    """A batch of single frames drawn as a pure function of (seed, step): from the whole
    dataset with map-label crops, or among `pool = (items, crops)` with predicted crops."""
    rng = np.random.default_rng([seed, step])
    items, picks = [], []
    for _ in range(cfg.batch):
        if pool is None:
            rec = ds[int(rng.integers(len(ds)))]
            items.append((rec, int(rng.integers(rec.length + 1))))
        else:
            picks.append(int(rng.integers(len(pool[0]))))
            i, t = pool[0][picks[-1]]
            items.append((ds[i], t))
    w = ds.window_arrays(items, 1, grid, render, maps=pool is None)
    if pool is None:
        crop = np.asarray(label_crops(cfg.crop)(w["map_label"][:, 0], w["pose"][:, 0]))
    else:
        crop = pool[1][np.asarray(picks)].astype(np.float32) / 255.0
    return {"rgb": w["rgb"][:, 0], "crop": crop, "monitor": w["monitor"][:, 0]}


def train_monitor(cfg: MonitorTrainConfig, data: str | Path, workdir: str | Path,
                  resume: bool = False, stop_after: int | None = None, grid: int = 100,
                  quiet: bool = False, perception=None, perception_source: str = "") -> MonitorState:
    """Train (or resume) the monitor. With cfg.map_source "predicted", `perception` is
    (params, MappingConfig) of the perception whose maps feed it (`perception_source` names
    it in the checkpoint's meta); its grid replaces `grid`."""
    ds = TrajectoryDataset(data)
    pool = None
    if cfg.map_source == "predicted":
        if perception is None:
            raise ValueError("map_source 'predicted' needs the perception params and config")
        params, mcfg = perception
        grid = mcfg.grid_size
        pool = predicted_crops(ds, params, mcfg, cfg.crop, cfg.crop_trajectories,
                               cfg.crop_frames, quiet)
    render = batched_renderer(SimConfig.default(resolution=cfg.image_size))
    step_fn, _, init = compiled_monitor(cfg)
    meta = {"kind": "monitor", "train": dataclasses.asdict(cfg), "data": str(data), "grid": grid,
            "perception": perception_source}
    return fit(name="monitor", state=init(cfg.seed), step_fn=step_fn,
               batch_fn=lambda s: frames_at(ds, s, cfg, grid, render, cfg.seed, pool),
               steps=cfg.steps, batch=cfg.batch, frames_per_batch=cfg.batch,
               checkpoint_every=cfg.checkpoint_every, log_every=cfg.log_every, workdir=workdir,
               meta=meta, resume=resume, stop_after=stop_after, quiet=quiet)

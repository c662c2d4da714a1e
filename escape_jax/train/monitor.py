"""Train the reactive local monitor on the monitor labels of expert frames (BCE, 87 logits).

Inputs per frame: the RGB frame and the egocentric crop of the semantic map around the agent.
Training uses the cumulative map *label* for the crop (the perception model's prediction at
test time); the frames are those of the expert trajectories, re-rendered at `image_size`.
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

from escape_jax import geometry
from escape_jax.config import SimConfig
from escape_jax.model.esm import normalise_frame
from escape_jax.model.monitor import Monitor, egocentric_crop
from escape_jax.train.config import MonitorTrainConfig
from escape_jax.train.dataset import TrajectoryDataset
from escape_jax.train.loop import fit
from escape_jax.train.optim import make_optimizer
from escape_jax.train.perception import batched_renderer, weighted_bce


@struct.dataclass
class MonitorState:
    step: jax.Array
    params: Any
    opt_state: Any


def monitor_inputs(rgb, map_label, pose, cfg: MonitorTrainConfig, cell: float = 0.25):
    """(normalised frame, egocentric crop) of one frame; pose is relative to the map's centre."""
    g = map_label.shape[0]
    agent = geometry.cell_index(pose[:2], g, cell, jnp.zeros(2))
    crop = egocentric_crop(map_label.astype(jnp.float32), agent, pose[2], cfg.crop)
    return normalise_frame(rgb, cfg.image_size), crop


@functools.lru_cache(maxsize=8)
def compiled_monitor(cfg: MonitorTrainConfig):
    model = Monitor(width=cfg.width)
    tx = make_optimizer(cfg.lr, cfg.steps, cfg.warmup, cfg.weight_decay, cfg.clip)

    def logits_fn(params, batch):
        x, crop = jax.vmap(lambda r, m, p: monitor_inputs(r, m, p, cfg))(
            batch["rgb"], batch["map_label"], batch["pose"])
        return model.apply(params, x, crop)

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
              seed: int) -> dict:
    """A batch of single frames drawn as a pure function of (seed, step)."""
    rng = np.random.default_rng([seed, step])
    items = []
    for _ in range(cfg.batch):
        i = int(rng.integers(len(ds)))
        rec = ds[i]
        items.append((rec, int(rng.integers(rec.length + 1))))
    w = ds.window_arrays(items, 1, grid, render)
    return {"rgb": w["rgb"][:, 0], "map_label": w["map_label"][:, 0], "pose": w["pose"][:, 0],
            "monitor": w["monitor"][:, 0]}


def train_monitor(cfg: MonitorTrainConfig, data: str | Path, workdir: str | Path,
                  resume: bool = False, stop_after: int | None = None, grid: int = 100,
                  quiet: bool = False) -> MonitorState:
    ds = TrajectoryDataset(data)
    render = batched_renderer(SimConfig.default(resolution=cfg.image_size))
    step_fn, _, init = compiled_monitor(cfg)
    meta = {"kind": "monitor", "train": dataclasses.asdict(cfg), "data": str(data), "grid": grid}
    return fit(name="monitor", state=init(cfg.seed), step_fn=step_fn,
               batch_fn=lambda s: frames_at(ds, s, cfg, grid, render, cfg.seed),
               steps=cfg.steps, batch=cfg.batch, frames_per_batch=cfg.batch,
               checkpoint_every=cfg.checkpoint_every, log_every=cfg.log_every, workdir=workdir,
               meta=meta, resume=resume, stop_after=stop_after, quiet=quiet)

"""The training loop both trainers share: resume, jitted steps, logging, checkpoints, curves.

`fit` owns everything that is not specific to a model: it restores the last checkpoint when
asked (checking the run's meta), refuses to overwrite a workdir silently, places the state
replicated and each batch sharded, logs metrics and frames/s as JSON lines, checkpoints every
`checkpoint_every` steps and at the end, and draws the loss curves. It runs unchanged on
several processes after `jax.distributed.initialize` (tests/train/test_parallel.py).
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Callable

import jax
import numpy as np
from jax.sharding import NamedSharding, PartitionSpec as P

from escape_jax.errors import UserError
from escape_jax.progress import Progress
from escape_jax.train.checkpoint import Checkpointer
from escape_jax.train.logs import MetricsLog, plot_curves


def data_sharding(num_devices: int | None = None):
    """Shard the leading (batch) axis over the first `num_devices` devices (default: all);
    replicate everything else."""
    devices = jax.devices()[: num_devices or jax.device_count()]
    mesh = jax.sharding.Mesh(np.asarray(devices), ("batch",),
                             axis_types=(jax.sharding.AxisType.Auto,))
    return NamedSharding(mesh, P("batch")), NamedSharding(mesh, P())


def place_batch(batch: dict, shard: NamedSharding) -> dict:
    """The global batch as arrays sharded over the batch axis. Every process draws the same
    global batch (it is a pure function of the step); with several processes each hands over
    only the rows of its own devices, which are contiguous in `jax.devices()` order."""
    n = jax.process_count()
    if n == 1:
        return jax.device_put(batch, shard)
    i = jax.process_index()

    def local(x):
        rows = x.shape[0] // n
        return jax.make_array_from_process_local_data(shard, x[i * rows:(i + 1) * rows], x.shape)

    return jax.tree.map(local, batch)


def fit(*, name: str, state, step_fn: Callable, batch_fn: Callable[[int], dict], steps: int,
        batch: int, frames_per_batch: int, checkpoint_every: int, log_every: int,
        workdir: str | Path, meta: dict, resume: bool, stop_after: int | None = None,
        quiet: bool = False, num_devices: int | None = None, curves=("loss",),
        meta_defaults: dict | None = None):
    """Run `state = step_fn(state, batch_fn(step))` from the resumed step to `steps`.

    `meta_defaults` stands in for meta keys an older checkpoint lacks (`Checkpointer.restore`)."""
    shard, repl = data_sharding(num_devices)
    if batch % shard.mesh.size:
        raise UserError(f"batch {batch} is not divisible by {shard.mesh.size} devices")
    ckpt = Checkpointer(workdir)
    lead = jax.process_index() == 0           # one process writes the log and the curves
    log = MetricsLog(workdir)
    if ckpt.latest_step() is not None:
        if not resume:
            ckpt.close()
            raise UserError(f"{workdir} already holds checkpoints; pass --resume or use a new "
                             f"workdir")
        state, _, _ = ckpt.restore_latest(state, meta, meta_defaults)
    state = jax.device_put(state, repl)
    start = int(state.step)
    end = steps if stop_after is None else min(steps, stop_after)
    with Progress(end - start, name, quiet=quiet) as bar:
        for step in range(start, end):
            t0 = time.perf_counter()
            state, m = step_fn(state, place_batch(batch_fn(step), shard))
            if (step + 1) % log_every == 0 or step + 1 == end:
                m = {k: float(v) for k, v in m.items()}
                fps = frames_per_batch / (time.perf_counter() - t0)
                if lead:
                    log.write(step=step + 1, frames_per_s=fps, **m)
                bar.update(0, loss=m["loss"], fps=fps)
            bar.update(1)
            if (step + 1) % checkpoint_every == 0 or step + 1 == end:
                ckpt.save(step + 1, state, meta)
    ckpt.close()
    rows = log.read() if lead else []
    if rows:
        plot_curves(rows, list(curves), Path(workdir) / "loss.png")
    return state

"""Orbax checkpoints that record their config and data split, and refuse to resume a mismatch.

A workdir holds `checkpoints/<step>/{state,meta}`; `meta` is JSON with the resolved config, the
data split and anything else the run wants to record. `restore_latest` checks it against the
current run's meta and names the keys that differ, so a `--resume` with another config fails
loudly instead of continuing silently.
"""

from __future__ import annotations

import json
from pathlib import Path

import jax
import orbax.checkpoint as ocp


class CheckpointError(ValueError):
    """A checkpoint is missing, unreadable, or belongs to another configuration."""


class Checkpointer:
    def __init__(self, workdir: str | Path, keep: int = 2):
        self.dir = Path(workdir).resolve() / "checkpoints"
        self.mgr = ocp.CheckpointManager(self.dir, options=ocp.CheckpointManagerOptions(
            max_to_keep=keep, create=True))

    def latest_step(self) -> int | None:
        return self.mgr.latest_step()

    def save(self, step: int, state, meta: dict) -> None:
        self.mgr.save(step, args=ocp.args.Composite(state=ocp.args.StandardSave(state),
                                                    meta=ocp.args.JsonSave(_jsonable(meta))),
                      force=True)
        self.mgr.wait_until_finished()

    def restore(self, step: int, like, expect_meta: dict | None = None):
        """(state, meta) at `step`; `like` is a pytree with the expected shapes and dtypes."""
        abstract = jax.tree.map(ocp.utils.to_shape_dtype_struct, like)
        try:
            out = self.mgr.restore(step, args=ocp.args.Composite(
                state=ocp.args.StandardRestore(abstract), meta=ocp.args.JsonRestore()))
        except FileNotFoundError as e:
            raise CheckpointError(f"{self.dir}/{step}: checkpoint is incomplete ({e})") from None
        except Exception as e:  # orbax raises many kinds on corrupt data; name the file
            raise CheckpointError(f"{self.dir}/{step}: cannot read checkpoint "
                                  f"({type(e).__name__}: {e})") from None
        meta = out["meta"]
        if expect_meta is not None:
            diff = _diff(_jsonable(expect_meta), meta)
            if diff:
                raise CheckpointError(f"{self.dir}/{step} was written by another configuration; "
                                      f"differences: {'; '.join(diff)}")
        return out["state"], meta

    def restore_latest(self, like, expect_meta: dict | None = None):
        step = self.latest_step()
        if step is None:
            raise CheckpointError(f"{self.dir}: no checkpoint to resume from")
        state, meta = self.restore(step, like, expect_meta)
        return state, meta, step

    def close(self) -> None:
        self.mgr.close()


def _jsonable(x):
    return json.loads(json.dumps(x, default=str))


def _diff(want: dict, got: dict, prefix: str = "") -> list[str]:
    out = []
    for k in sorted(set(want) | set(got)):
        a, b = want.get(k, "<absent>"), got.get(k, "<absent>")
        if isinstance(a, dict) and isinstance(b, dict):
            out += _diff(a, b, f"{prefix}{k}.")
        elif a != b:
            out.append(f"{prefix}{k}: run has {a!r}, checkpoint has {b!r}")
    return out

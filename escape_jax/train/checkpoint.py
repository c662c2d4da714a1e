"""Orbax checkpoints that record their config and data split, and refuse to resume a mismatch.

A workdir holds `checkpoints/<step>/{state,meta}`; `meta` is JSON with the resolved config, the
data split and anything else the run wants to record. `restore_latest` checks it against the
current run's meta and names the keys that differ, so a `--resume` with another config fails
loudly instead of continuing silently.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import jax
import orbax.checkpoint as ocp

from escape_jax.errors import UserError


class CheckpointError(UserError):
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

    def restore(self, step: int, like, expect_meta: dict | None = None,
                defaults: dict | None = None):
        """(state, meta) at `step`; `like` is a pytree with the expected shapes and dtypes.

        `defaults` (nested like the meta) gives the value of a key the checkpoint's meta lacks:
        a config field added after the checkpoint was written was at its default then."""
        def read(**items):
            try:
                return self.mgr.restore(step, args=ocp.args.Composite(**items))
            except FileNotFoundError as e:
                raise CheckpointError(f"{self.dir}/{step}: checkpoint is incomplete ({e})") from None
            except Exception as e:  # orbax raises many kinds on corrupt data; name the file
                raise CheckpointError(f"{self.dir}/{step}: cannot read checkpoint "
                                      f"({type(e).__name__}: {e})") from None

        # the meta first: another config often means another state structure, and the
        # differing keys say more than orbax's tree mismatch
        meta = read(meta=ocp.args.JsonRestore())["meta"]
        if expect_meta is not None:
            diff = _diff(_jsonable(expect_meta), meta, _jsonable(defaults or {}))
            if diff:
                raise CheckpointError(f"{self.dir}/{step} was written by another configuration; "
                                      f"differences: {'; '.join(diff)}")
        abstract = jax.tree.map(ocp.utils.to_shape_dtype_struct, like)
        out = read(state=ocp.args.StandardRestore(abstract))
        return out["state"], meta

    def restore_latest(self, like, expect_meta: dict | None = None,
                       defaults: dict | None = None):
        step = self.latest_step()
        if step is None:
            raise CheckpointError(f"{self.dir}: no checkpoint to resume from")
        state, meta = self.restore(step, like, expect_meta, defaults)
        return state, meta, step

    def close(self) -> None:
        self.mgr.close()


def _jsonable(x):
    return json.loads(json.dumps(x, default=str))


def _diff(want: dict, got: dict, defaults: dict, prefix: str = "") -> list[str]:
    out = []
    for k in sorted(set(want) | set(got)):
        a, b = want.get(k, "<absent>"), got.get(k, defaults.get(k, "<absent>"))
        if isinstance(a, dict) and isinstance(b, dict):
            sub = defaults.get(k)
            out += _diff(a, b, sub if isinstance(sub, dict) else {}, f"{prefix}{k}.")
        elif a != b:
            out.append(f"{prefix}{k}: run has {a!r}, checkpoint has {b!r}")
    return out


SHIPPED = Path(__file__).resolve().parent.parent / "data" / "checkpoints"


def export_params(src_workdir: str | Path, dst: str | Path, like, name: str | None = None) -> Path:
    """Copy the latest checkpoint's parameters (no optimiser state) to `dst` for shipping;
    `name` labels it in run summaries (default: the folder's name)."""
    ck = Checkpointer(src_workdir)
    state, meta, step = ck.restore_latest(like)
    ck.close()
    return save_params(dst, state.params, {**meta, **({"name": name} if name else {})}, step)


def save_params(dst: str | Path, params, meta: dict, step: int) -> Path:
    """Write an exported folder (parameters and meta.json) at `dst`, replacing an earlier
    export there whole; any other existing folder is refused."""
    dst = Path(dst).resolve()
    if dst.exists():
        if not (dst / "meta.json").is_file():
            raise CheckpointError(f"{dst}: exists and is not an exported checkpoint; "
                                  "not overwriting it")
        shutil.rmtree(dst)                       # replace the previous export whole
    mgr = ocp.CheckpointManager(dst, options=ocp.CheckpointManagerOptions(max_to_keep=1, create=True))
    mgr.save(step, args=ocp.args.Composite(params=ocp.args.StandardSave(params),
                                           meta=ocp.args.JsonSave({**meta, "step": step})),
             force=True)
    mgr.wait_until_finished()
    mgr.close()
    (dst / "meta.json").write_text(json.dumps({**_jsonable(meta), "step": step}, indent=1))
    return dst


def read_meta(path: str | Path) -> dict:
    """The run's meta (configs, data) of an exported folder, to build matching shapes."""
    f = Path(path) / "meta.json"
    if not f.exists():
        raise CheckpointError(f"{path}: no meta.json (not an exported checkpoint)")
    try:
        return json.loads(f.read_text())
    except json.JSONDecodeError as e:
        raise CheckpointError(f"{f}: corrupt ({e.msg})") from None


def load_params(path: str | Path, like_params):
    """(params, meta) from an exported folder; missing or corrupt folders raise CheckpointError."""
    path = Path(path).resolve()
    if not path.exists():
        raise CheckpointError(f"{path}: no such checkpoint folder")
    mgr = ocp.CheckpointManager(path)
    step = mgr.latest_step()
    if step is None:
        raise CheckpointError(f"{path}: holds no checkpoint")
    abstract = jax.tree.map(ocp.utils.to_shape_dtype_struct, like_params)
    try:
        out = mgr.restore(step, args=ocp.args.Composite(
            params=ocp.args.StandardRestore(abstract), meta=ocp.args.JsonRestore()))
    except Exception as e:  # noqa: BLE001 - orbax raises many kinds on corrupt data
        raise CheckpointError(f"{path}/{step}: cannot read parameters ({type(e).__name__}: {e})") from None
    finally:
        mgr.close()
    return out["params"], out["meta"]

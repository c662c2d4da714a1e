"""`escape eval perception`: the shipped (or given) perception and monitor on a split.

The split's expert trajectories are replayed into labelled frames (`escape alfred collect`,
cached under `runs/cache/`), then scored by `eval.perception`. `--data` may also name a dataset
folder written by `escape alfred collect`.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from pathlib import Path

import jax.numpy as jnp
import numpy as np

from escape_jax import mapping
from escape_jax.alfred.data import source_name
from escape_jax.config import SimConfig
from escape_jax.errors import UserError
from escape_jax.eval import PERCEPTION_TRAJECTORIES
from escape_jax.eval.perception import evaluate_perception, monitor_scores
from escape_jax.model.config import MappingConfig
from escape_jax.records import MONITOR_KEY, TrajectoryDataset
from escape_jax.train.checkpoint import SHIPPED, load_params, read_meta
from escape_jax.train.config import MonitorTrainConfig


def dataset_for(split: str, data, layouts, limit: int | None, mcfg: MappingConfig) -> Path:
    if data is not None and (Path(data) / "index.jsonl").exists():
        return Path(data)
    from escape_jax.train.collect import collect_alfred

    key = hashlib.sha1(json.dumps([split, str(data), str(layouts), limit, mcfg.image_size,
                                   mcfg.grid_size, MONITOR_KEY]).encode()).hexdigest()[:10]
    out = Path("runs/cache") / f"{split}-{key}"
    if not (out / "index.jsonl").exists():
        collect_alfred(split, out, mcfg.image_size, mcfg.grid_size, mcfg.cell, limit, data, layouts)
    return out


def shipped_perception(source: str = "escape") -> Path:
    """The shipped checkpoint a source reads by default: ESCAPE's memory (perception_cpu),
    or for film the same backbone trained on with a depth head (film_cpu)."""
    return SHIPPED / ("film_cpu" if source == "film" else "perception_cpu")


def perception_config(path=None, source: str = "escape"):
    """(folder, MappingConfig, meta) of an exported perception checkpoint (default: the
    source's shipped one), from its meta alone (no parameters read).

    The config samples with gathers whatever the run trained with (`dense_sampling` gives the
    same numbers; the gather's forward is the faster one)."""
    path = Path(path) if path else shipped_perception(source)
    meta = read_meta(path)
    return path, dataclasses.replace(MappingConfig(**meta["mapping"]), dense_sampling=False), meta


def load_perception(path=None, source: str = "escape"):
    """(params, MappingConfig, meta) of an exported perception checkpoint (default: the
    source's shipped one)."""
    path, mcfg, meta = perception_config(path, source)
    params, _ = load_params(path, mapping.init_params(0, mcfg))
    return params, mcfg, meta


def load_monitor(path=None):
    """(params, MonitorTrainConfig) of an exported monitor checkpoint (default: shipped)."""
    from escape_jax.train.monitor import compiled_monitor

    path = Path(path) if path else SHIPPED / "monitor_cpu"
    cfg = MonitorTrainConfig(**read_meta(path)["train"])
    params, _ = load_params(path, compiled_monitor(cfg)[2](0).params)
    return params, cfg


def monitor_eval(params, cfg: MonitorTrainConfig, ds: TrajectoryDataset, perception,
                 trajectories: int = PERCEPTION_TRAJECTORIES, frames: int = 48) -> dict:
    """Monitor precision/recall on the first `frames` frames of each trajectory, its map crop
    predicted by `perception` = (params, MappingConfig), as at test time."""
    from escape_jax.train.monitor import compiled_monitor, predicted_crops
    from escape_jax.records import batched_renderer

    _, logits_fn, _ = compiled_monitor(cfg)
    items, crops = predicted_crops(ds, *perception, cfg.crop, trajectories, frames)
    render = batched_renderer(SimConfig.default(resolution=cfg.image_size))
    recs = {i: ds[i] for i in {i for i, _ in items}}      # read each trajectory once
    preds, labels = [], []
    for k in range(0, len(items), 32):
        chunk = items[k:k + 32]
        w = ds.window_arrays([(recs[i], t) for i, t in chunk], 1, perception[1].grid_size,
                             render, maps=False)
        batch = {"rgb": jnp.asarray(w["rgb"][:, 0]),
                 "crop": jnp.asarray(crops[k:k + len(chunk)].astype(np.float32) / 255.0)}
        preds.append(np.asarray(logits_fn(params, batch)) > 0)
        labels.append(w["monitor"][:, 0])
    return monitor_scores(np.concatenate(preds), np.concatenate(labels))


def main(split: str, data=None, layouts=None, limit: int | None = PERCEPTION_TRAJECTORIES,
         as_json: bool = False, perception=None, monitor=None, frames: int = 32,
         control: str = "none", source: str = "escape") -> int:
    """Map and image mIoU (and Floor IoU; depth AbsRel and delta < 1.25 with a depth head),
    then monitor scores, on the first `limit` trajectories (None: all) of the split or of
    `data`, of the checkpoint `perception` (default: shipped) read as `source` (escape or
    film). With `control` "black" or "shift" the same model is scored on black frames / a
    shifted grid origin (`evaluate_perception`); the monitor is then skipped, and for film
    always (it was trained on ESCAPE's map crops)."""
    if source == "film":
        from escape_jax.agent.perception import check_film

        check_film(perception)
        if monitor not in (None, "none"):
            raise UserError("escape eval perception --perception film scores no monitor: "
                            "drop --monitor")
        monitor = "none"
    params, mcfg, meta = load_perception(perception, source)
    split_name = source_name(split, data)
    ds_path = dataset_for(split, data, layouts, limit, mcfg)
    res = evaluate_perception(params, mcfg, str(ds_path), frames=frames, limit=limit,
                              control=control, source=source)
    tag = {} if control == "none" else {"control": control}
    tag = tag if source == "escape" else {**tag, "perception": source}
    names = [("map_miou", "mIoU"), ("image_miou", "mIoU"), ("floor_iou", "IoU")]
    names += [(k, "mIoU" if k.startswith("map_miou_") else "fraction")
              for k in res if k.startswith(("map_miou_", "map_recall_"))]
    names += [("map_classes", "classes"), ("map_false_classes", "classes")]
    if res["depth_absrel"] is not None:
        names += [("depth_absrel", "AbsRel"), ("depth_delta1", "fraction")]
    lines = [{"name": name, "split": split_name, "value": res[name], "unit": unit,
              "n": res["n"], "frames": frames, **tag} for name, unit in names]
    if control == "none" and monitor != "none" and (monitor or (SHIPPED / "monitor_cpu").exists()):
        mparams, cfg = load_monitor(monitor)
        sc = monitor_eval(mparams, cfg, TrajectoryDataset(ds_path), (params, mcfg),
                          trajectories=res["n"])
        for k in ("precision", "recall", "f1"):
            lines.append({"name": f"monitor_{k}", "split": split_name, "value": sc[k],
                          "unit": "fraction"})
    suffix = "" if control == "none" else f" (control: {control})"
    suffix += "" if source == "escape" else f" [{source}]"
    for line in lines:
        print(json.dumps(line) if as_json else
              f"{line['name']:16s} {split_name}: {line['value']:.4f}{suffix}")
    return 0

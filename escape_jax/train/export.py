"""Export trained runs into the package's shipped checkpoints (parameters only).

    python -m escape_jax.train.export runs/perception_cpu6 runs/monitor_cpu6

writes `escape_jax/data/checkpoints/{perception_cpu,monitor_cpu}/` with a `meta.json` that
records the configs, the data and the step, which is what `escape eval perception` loads;
`--out DIR` (one run) writes DIR instead, e.g. a stage to fine-tune from.

    python -m escape_jax.train.export --switch SRC --out OUT --map-set lift_winner=true [--name N]

copies the exported perception folder SRC to OUT with mapping switches changed that change no
parameter (how the lift reads the frame, for instance); a switch that would add, drop or
reshape a parameter is refused, and the meta records what was switched, from what.

    python -m escape_jax.train.export --switch SRC --image-side DONOR --out OUT [--map-set ...]

also puts DONOR's 2D side (`IMAGE_SIDE`: backbone, pixel head, depth head, class vectors) in
place of SRC's: the memory then reads the frame through a 2D side trained on longer (the
FILM-style baseline's later image stages, experiments/film.sh) without a joint stage. Refused
unless DONOR's 2D side has SRC's configuration and shapes.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import orbax.checkpoint as ocp

from escape_jax.errors import UserError
from escape_jax.model.config import MappingConfig
from escape_jax.train.checkpoint import SHIPPED, CheckpointError, export_params
from escape_jax.train.config import MonitorTrainConfig, PerceptionTrainConfig


def run_meta(workdir: str | Path) -> dict:
    """The meta JSON of a training workdir's latest checkpoint."""
    mgr = ocp.CheckpointManager(Path(workdir).resolve() / "checkpoints")
    step = mgr.latest_step()
    if step is None:
        raise CheckpointError(f"{workdir}: no checkpoint")
    meta = mgr.restore(step, args=ocp.args.Composite(meta=ocp.args.JsonRestore()))["meta"]
    mgr.close()
    return meta


def export(workdir: str | Path, out: str | Path | None = None, name: str | None = None) -> Path:
    meta = run_meta(workdir)
    if meta["kind"] == "perception":
        from escape_jax.train.perception import compiled_step, init_state

        # the template needs shapes only: never read the run's `init` folder for it
        tcfg = dataclasses.replace(PerceptionTrainConfig(**meta["train"]), init="")
        mcfg = MappingConfig(**meta["mapping"])
        like = init_state(mcfg, tcfg, compiled_step(mcfg, tcfg)[1])
        return export_params(workdir, out or SHIPPED / f"perception_{tcfg.mapping}", like, name)
    if meta["kind"] == "monitor":
        from escape_jax.train.monitor import compiled_monitor

        cfg = MonitorTrainConfig(**meta["train"])
        return export_params(workdir, out or SHIPPED / "monitor_cpu",
                             compiled_monitor(cfg)[2](cfg.seed), name)
    raise CheckpointError(f"{workdir}: unknown run kind {meta['kind']!r}")


# the parameters that read the frame into per-pixel features, class masks and depth, and the
# MappingConfig fields that shape or give meaning to them
IMAGE_SIDE = ("backbone", "pixel_head", "depth_head", "grounder/class_embed")
IMAGE_FIELDS = ("image_size", "fov_deg", "backbone", "width", "num_classes", "mask_dim",
                "class_embed", "fine_masks", "depth_bins", "depth_max")


def _image_side(params, donor, new: MappingConfig) -> tuple[dict, str]:
    """(`params` with the 2D side (`IMAGE_SIDE`) of the exported folder `donor`, the donor's
    name); the donor's 2D side must be configured as the output `new` is, switches included
    (a 2D side trained at 256 px goes into a memory switched to `image_size=256`)."""
    from escape_jax import mapping
    from escape_jax.train.checkpoint import load_params, read_meta

    meta = read_meta(donor)
    if meta.get("kind") != "perception":
        raise CheckpointError(f"{donor}: not an exported perception checkpoint")
    theirs = MappingConfig(**meta["mapping"])
    diff = [f for f in IMAGE_FIELDS if getattr(theirs, f) != getattr(new, f)]
    if diff:
        raise CheckpointError(f"{donor}: its 2D side differs in {', '.join(diff)}")
    given, _ = load_params(donor, mapping.init_params(0, theirs))
    new = {**params, "params": dict(params["params"])}
    for path in IMAGE_SIDE:
        top, *rest = path.split("/")
        if top not in given["params"] or top not in new["params"]:
            raise CheckpointError(f"{donor}: no {path} to take")
        if rest:
            new["params"][top] = {**new["params"][top], rest[0]: given["params"][top][rest[0]]}
        else:
            new["params"][top] = given["params"][top]
    return new, meta.get("name", str(donor))


def switch(src: str | Path, out: str | Path, sets: dict, name: str | None = None,
           image_side: str | Path | None = None) -> Path:
    """Write `out`: the exported perception folder `src` with the mapping switches `sets`
    (field -> value), the parameters bit for bit; refused where the parameters' shapes would
    change (the switch then needs training, not a copy). With `image_side`, that exported
    folder's 2D side replaces `src`'s (`_image_side`)."""
    import jax

    from escape_jax import mapping
    from escape_jax.train.checkpoint import load_params, read_meta, save_params

    if Path(out).resolve() == Path(src).resolve():
        raise CheckpointError("--out must differ from the source folder (it is replaced whole)")
    meta = read_meta(src)
    if meta.get("kind") != "perception":
        raise CheckpointError(f"{src}: not an exported perception checkpoint")
    old = MappingConfig(**meta["mapping"])
    new = dataclasses.replace(old, **sets)
    shapes = [[(k, v.shape) for k, v in jax.tree_util.tree_flatten_with_path(
        jax.eval_shape(lambda c=c: mapping.init_params(0, c)))[0]] for c in (old, new)]
    if shapes[0] != shapes[1]:
        raise CheckpointError(f"{src}: {sorted(sets)} would change the parameters; a switch "
                              "copied onto an export must leave them as they are")
    params, _ = load_params(src, mapping.init_params(0, old))
    record = {"from": meta.get("name", str(src)), "set": sets}
    if image_side:
        params, record["image_side"] = _image_side(params, image_side, new)
    meta = {**meta, "mapping": dataclasses.asdict(new),
            "switches": [*meta.get("switches", []), record], **({"name": name} if name else {})}
    return save_params(out, params, meta, int(meta.get("step", 0)))


def main(argv=None) -> int:
    from escape_jax.config import parse_overrides

    ap = argparse.ArgumentParser(prog="python -m escape_jax.train.export")
    ap.add_argument("workdirs", nargs="*", help="training workdirs to export")
    ap.add_argument("--out", default=None, help="destination folder (one workdir only)")
    ap.add_argument("--switch", metavar="SRC", default=None,
                    help="an exported perception folder to copy to --out with --map-set switches")
    ap.add_argument("--map-set", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--image-side", metavar="DONOR", default=None,
                    help="with --switch: take the 2D side (backbone, pixel and depth heads, "
                         "class vectors) from this exported perception folder")
    ap.add_argument("--name", default=None,
                    help="the export's (or --switch copy's) label in run summaries")
    a = ap.parse_args(argv)
    if a.switch:
        if a.workdirs or not a.out or not (a.map_set or a.image_side):
            ap.error("--switch SRC takes --out and at least one --map-set (or --image-side), "
                     "and no workdirs")
        try:
            out = switch(a.switch, a.out, parse_overrides(MappingConfig, a.map_set), a.name,
                         a.image_side)
        except UserError as e:
            raise SystemExit(f"error: {e}") from None
        print(f"switched {a.switch} -> {out}")
        return 0
    if a.image_side:
        ap.error("--image-side goes with --switch SRC")
    if not a.workdirs:
        ap.error("give training workdirs to export (or --switch SRC)")
    if (a.out or a.name) and len(a.workdirs) != 1:
        ap.error("--out and --name take exactly one workdir")
    for w in a.workdirs:
        print(f"exported {w} -> {export(w, a.out, a.name)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Export trained runs into the package's shipped checkpoints (parameters only).

    python -m escape_jax.train.export runs/perception_cpu6 runs/monitor_cpu6

writes `escape_jax/data/checkpoints/{perception_cpu,monitor_cpu}/` with a `meta.json` that
records the configs, the data and the step, which is what `escape eval perception` loads;
`--out DIR` (one run) writes DIR instead, e.g. a stage to fine-tune from.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import orbax.checkpoint as ocp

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


def export(workdir: str | Path, out: str | Path | None = None) -> Path:
    meta = run_meta(workdir)
    if meta["kind"] == "perception":
        from escape_jax.train.perception import compiled_step, init_state

        # the template needs shapes only: never read the run's `init` folder for it
        tcfg = dataclasses.replace(PerceptionTrainConfig(**meta["train"]), init="")
        mcfg = MappingConfig(**meta["mapping"])
        like = init_state(mcfg, tcfg, compiled_step(mcfg, tcfg)[1])
        return export_params(workdir, out or SHIPPED / f"perception_{tcfg.mapping}", like)
    if meta["kind"] == "monitor":
        from escape_jax.train.monitor import compiled_monitor

        cfg = MonitorTrainConfig(**meta["train"])
        return export_params(workdir, out or SHIPPED / "monitor_cpu",
                             compiled_monitor(cfg)[2](cfg.seed))
    raise CheckpointError(f"{workdir}: unknown run kind {meta['kind']!r}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m escape_jax.train.export")
    ap.add_argument("workdirs", nargs="+", help="training workdirs to export")
    ap.add_argument("--out", default=None, help="destination folder (one workdir only)")
    a = ap.parse_args(argv)
    if a.out and len(a.workdirs) != 1:
        ap.error("--out takes exactly one workdir")
    for w in a.workdirs:
        print(f"exported {w} -> {export(w, a.out)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

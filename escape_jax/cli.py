"""The `escape` command: thin argument parsing over importable functions.

Every subcommand that reports a figure takes `--json` and then prints one JSON object per line
with at least `name`, `value` and `unit`. Heavy modules are imported inside the handlers so
`escape --help` stays instant. Bad input (a `UserError`, or a file that is not there) is one
line on stderr and exit code 2; any other exception is a bug and keeps its traceback.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

from escape_jax.errors import UserError
from escape_jax.eval import PERCEPTION_TRAJECTORIES


def _data_args(p: argparse.ArgumentParser, split_default: str = "valid_seen",
               limit_default: int | None = None) -> None:
    p.add_argument("--data", default=None,
                   help="a .jsonl.gz of trajectories or an ALFRED json_2.1.0/<split> folder "
                        "(default: the vendored copy)")
    p.add_argument("--layouts", default=None, help="folder of FloorPlanN-*.json layouts "
                   "(default: the vendored copy)")
    p.add_argument("--split", default=split_default,
                   help="train, valid_seen or dev_unseen (ignored with --data)")
    p.add_argument("--limit", type=int, default=limit_default,
                   help="at most this many trajectories" + (
                       "" if limit_default is None else f" (default {limit_default})"))
    p.add_argument("--json", action="store_true", help="print JSON lines")


def _print_json(lines) -> None:
    for line in lines:
        print(json.dumps(line), flush=True)


# -- sim ----------------------------------------------------------------------------------
def cmd_sim_render(a) -> int:
    from escape_jax.config import SimConfig
    from escape_jax.catalog import load_scene
    from escape_jax.sim.env import Env
    from escape_jax.sim.viz import frame_panel, save_png

    cfg = SimConfig.default(resolution=a.resolution)
    state, info = load_scene(a.scene, cfg, seed=a.seed)
    if a.x is not None or a.z is not None:
        import jax.numpy as jnp
        xz = state.agent_xz
        state = state.replace(agent_xz=jnp.array([a.x if a.x is not None else xz[0],
                                                  a.z if a.z is not None else xz[1]], jnp.float32))
    if a.yaw is not None:
        state = state.replace(yaw=state.yaw * 0 + a.yaw)
    if a.horizon is not None:
        state = state.replace(horizon=state.horizon * 0 + a.horizon)
    env = Env(cfg)
    env.check_pose(state)
    frame = env.render(state)
    save_png(a.out, frame_panel(frame))
    x, z = (float(v) for v in state.agent_xz)
    print(f"wrote {a.out}: scene {info.name}, pose x={x:.2f} z={z:.2f} yaw={int(state.yaw)} "
          f"horizon={int(state.horizon)}; RGB | semantic | depth")
    return 0


# -- alfred -------------------------------------------------------------------------------
def cmd_alfred_build(a) -> int:
    from escape_jax.alfred.scenes import build_all

    summary = build_all(data=a.data, layouts=a.layouts, out=a.out or "runs/alfred_scenes",
                        split=a.split, limit=a.limit)
    print(json.dumps(summary) if a.json else json.dumps(summary, indent=1))
    return 0


def cmd_alfred_replay(a) -> int:
    from escape_jax.alfred.replay import run

    rep = run(split=a.split, data=a.data, layouts=a.layouts, limit=a.limit, pool=a.pool,
              stride=a.stride, progress=not a.json)
    if a.json:
        _print_json(rep["metrics"])
    else:
        for f in rep["failures"]:
            print(f"FAIL {f}")
        for m in rep["metrics"]:
            extra = f" ({m['action']})" if "action" in m else ""
            print(f"{m['name']}{extra}: {m['value']:.3f} (n={m.get('n', '?')})")
    return 0


def cmd_expert(a) -> int:
    from escape_jax.expert.run import main as expert_main

    return expert_main(data=a.data, layouts=a.layouts, split=a.split, limit=a.limit,
                       as_json=a.json, procedural=a.procedural, stride=a.stride,
                       instances=a.instances,
                       **({} if a.near_weight is None else {"near_weight": a.near_weight}))


# -- the agent ----------------------------------------------------------------------------
def cmd_evaluate(a) -> int:
    from escape_jax.agent.policy import PolicyConfig
    from escape_jax.config import parse_overrides
    from escape_jax.eval import evaluate as ev
    from escape_jax.eval.episodes import parse_shard

    if a.what == "merge":
        if len(a.dirs) != 1:
            raise UserError("usage: escape evaluate merge DIR")
        return ev.merge(a.dirs[0], a.json)
    if a.dirs:
        raise UserError(f"unexpected arguments {a.dirs}; did you mean `escape evaluate merge DIR`?")
    cfg = ev.EvalConfig(split=a.split, data=a.data, layouts=a.layouts, episodes=a.episodes,
                        perception=a.perception, instructions=a.instructions,
                        language=a.language, aep=not a.no_aep, seed=a.seed,
                        perception_dir=a.perception_dir, monitor_dir=a.monitor_dir,
                        parser_dir=a.parser_dir, masks=a.masks, mask_cells=a.mask_cells,
                        target_evidence=a.target_evidence, nav_max=a.nav_max,
                        policy=parse_overrides(PolicyConfig, a.policy_set) or None)
    if a.expert:
        return ev.expert(cfg, a.json)
    return ev.main(cfg, a.out, a.batch, parse_shard(a.shard), a.resume, a.video, a.json,
                   reuse=a.reuse)


# -- language -----------------------------------------------------------------------------
def cmd_parse(a) -> int:
    from escape_jax.language import cli_parse

    return cli_parse(a.text, steps=a.step or None, as_json=a.json, parser_dir=a.parser_dir)


def cmd_eval_parser(a) -> int:
    from escape_jax.language import cli_evaluate

    mode = True if a.goal_only else (False if a.with_steps else None)
    return cli_evaluate(a.split, a.data, mode, a.json, a.parser_dir, a.limit)


def cmd_eval_templates(a) -> int:
    from escape_jax.language.templates import cli_agreement

    return cli_agreement(a.split, a.data, a.json, a.limit)


def cmd_train_parser(a) -> int:
    from escape_jax.language.train import cli_check, cli_train

    if a.check:
        return cli_check(a.check, a.data)
    if not a.out:
        raise UserError("escape train parser needs --out DIR (or --check DIR)")
    return cli_train(a.out, a.data, a.seed, a.only)


# -- perception ---------------------------------------------------------------------------
def cmd_alfred_collect(a) -> int:
    from escape_jax.train.collect import main as collect_main

    return collect_main(split=a.split, out=a.out, preset=a.preset, limit=a.limit, data=a.data,
                        layouts=a.layouts, every=a.every, procedural=a.procedural)


def _perception_configs(a, train_sets: dict | None = None, map_sets: dict | None = None):
    """(PerceptionTrainConfig, MappingConfig) of the preset, `train_sets` forced over --set,
    `map_sets` defaults under --map-set."""
    from escape_jax.config import parse_overrides
    from escape_jax.model.config import MappingConfig
    from escape_jax.train.config import PerceptionTrainConfig, preset

    cfg = preset(PerceptionTrainConfig, a.preset,
                 **{**parse_overrides(PerceptionTrainConfig, a.set), **(train_sets or {})})
    mcfg = MappingConfig.preset(cfg.mapping,
                                **{**(map_sets or {}), **parse_overrides(MappingConfig, a.map_set)})
    return cfg, mcfg


def _train_perception(a, cfg, mcfg) -> None:
    from escape_jax.train.perception import train

    train(cfg, a.data, a.workdir, resume=a.resume, mcfg=mcfg, stop_after=a.stop_after)


def cmd_train_perception(a) -> int:
    _train_perception(a, *_perception_configs(a))
    print(f"trained perception ({a.preset}) in {a.workdir}")
    return 0


FILM_MAP = {"depth_bins": 16, "depth_max": 8.0, "class_embed": True}  # `escape train film` adds


def cmd_train_film(a) -> int:
    """The FILM-style mapper's 2D semantic head and depth head: the image objective on single
    frames with a depth head and class vectors, exported for `--perception film`."""
    from escape_jax.train.export import export

    for pair in a.set or []:
        if pair.startswith("objective=") and pair != "objective=image":
            raise UserError("escape train film trains the image objective (2D semantics and "
                            "depth on single frames): drop --set objective=...")
    cfg, mcfg = _perception_configs(a, {"objective": "image"}, FILM_MAP)
    if not (mcfg.depth_bins and mcfg.class_embed):
        raise UserError("the film mapper needs a depth head and class vectors: keep "
                        "depth_bins > 0 and class_embed=true")
    _train_perception(a, cfg, mcfg)
    out = export(a.workdir, a.export or Path(a.workdir) / "export")
    print(f"trained film ({a.preset}) in {a.workdir}, exported to {out}: "
          f"escape evaluate --perception film --perception-dir {out}")
    return 0


def cmd_train_monitor(a) -> int:
    from escape_jax.config import parse_overrides
    from escape_jax.model.config import MappingConfig
    from escape_jax.train.config import MonitorTrainConfig, preset
    from escape_jax.train.monitor import train_monitor

    cfg = preset(MonitorTrainConfig, a.preset, **parse_overrides(MonitorTrainConfig, a.set))
    grid = MappingConfig.preset("tiny" if a.preset == "tiny" else "cpu").grid_size
    perception = source = None
    if cfg.map_source == "predicted":
        from escape_jax.eval.run_perception import load_perception

        params, mcfg, _ = load_perception(a.perception)
        perception, source = (params, mcfg), str(a.perception or "shipped perception_cpu")
    train_monitor(cfg, a.data, a.workdir, resume=a.resume, grid=grid, perception=perception,
                  perception_source=source or "", stop_after=a.stop_after)
    print(f"trained monitor ({a.preset}) in {a.workdir}")
    return 0


def cmd_eval_perception(a) -> int:
    from escape_jax.eval.run_perception import main as eval_main

    return eval_main(split=a.split, data=a.data, layouts=a.layouts, limit=a.limit,
                     as_json=a.json, perception=a.perception_dir, monitor=a.monitor,
                     frames=a.frames, control=a.control, source=a.perception)


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="escape", description=__doc__.split("\n")[0],
        epilog=f"Compiled functions are kept between runs in JAX's persistent cache, "
               f"${CACHE_ENV} (default ~/.cache/escape_jax/jax); {CACHE_ENV}=off turns it off.")
    sub = ap.add_subparsers(dest="group", required=True)

    sim = sub.add_parser("sim", help="the embedded household simulator").add_subparsers(
        dest="cmd", required=True)
    r = sim.add_parser("render", help="write a PNG of a scene: RGB, semantic colours, depth")
    r.add_argument("--scene", default="toy",
                   help="toy | Kitchen:SEED | LivingRoom:SEED | Bedroom:SEED | Bathroom:SEED "
                        "(procedural) | FloorPlanN (ALFRED)")
    r.add_argument("--seed", type=int, default=0)
    r.add_argument("--x", type=float, default=None)
    r.add_argument("--z", type=float, default=None)
    r.add_argument("--yaw", type=int, default=None)
    r.add_argument("--horizon", type=int, default=None)
    r.add_argument("--resolution", type=int, default=300)
    r.add_argument("--out", default="render.png")
    r.set_defaults(fn=cmd_sim_render)

    al = sub.add_parser("alfred", help="ALFRED's floor plans and episodes").add_subparsers(
        dest="cmd", required=True)
    b = al.add_parser("build", help="convert ALFRED's metadata into simulator scenes")
    _data_args(b, "train")
    b.add_argument("--out", default=None, help="folder to write scene summaries to")
    b.set_defaults(fn=cmd_alfred_build)
    rp = al.add_parser("replay", help="replay the expert trajectories; report fidelity")
    _data_args(rp)
    rp.add_argument("--stride", type=int, default=1, help="replay every N-th trajectory")
    rp.add_argument("--pool", action="store_true",
                    help="build each scene from all vendored trajectories of its floor plan")
    rp.set_defaults(fn=cmd_alfred_replay)

    co = al.add_parser("collect", help="replay expert trajectories into a training dataset")
    _data_args(co, "train")
    co.add_argument("--out", required=True, help="dataset folder to write")
    co.add_argument("--preset", default="cpu", help="mapping preset fixing frame and grid size")
    co.add_argument("--every", type=int, default=1, help="take every N-th trajectory")
    co.add_argument("--procedural", type=int, default=0,
                    help="also record the expert on this many procedural episodes "
                         "(--limit 0: only those)")
    co.set_defaults(fn=cmd_alfred_collect)

    ev = sub.add_parser("evaluate", help="the ESCAPE agent on ALFRED episodes: SR, GC, PLWSR, "
                        "PLWGC, EF and the failure analysis ('merge DIR' combines shards)")
    ev.add_argument("what", nargs="?", choices=("run", "merge"), default="run")
    ev.add_argument("dirs", nargs="*", help=argparse.SUPPRESS)
    ev.add_argument("--split", default="valid_seen", help="valid_seen, dev_unseen or train")
    ev.add_argument("--data", default=None, help="a .jsonl.gz of trajectories instead")
    ev.add_argument("--layouts", default=None, help="folder of floor-plan layouts")
    ev.add_argument("--episodes", type=int, default=None,
                    help="this many episodes spread evenly over the split (default: all)")
    ev.add_argument("--batch", type=int, default=1,
                    help="episodes in lockstep (one vmapped perception step); 1 is fastest on a "
                         "2-core CPU, where one lane already keeps both cores busy and the "
                         "policy is Python per episode; raise it on a GPU")
    ev.add_argument("--perception", default="escape",
                    choices=("escape", "gt-masks", "film", "oracle"),
                    help="what the agent sees through (agent/perception.py); film needs "
                         "--perception-dir with a depth head")
    ev.add_argument("--masks", default="grounding", choices=("grounding", "agree", "static"),
                    help="escape's interaction masks: memory-driven grounding (the paper), "
                         "grounding where the frame's 2D classes agree with the target, or "
                         "static: the 2D class vectors alone (the paper's w/ SQ)")
    ev.add_argument("--mask-cells", action="store_true",
                    help="escape / gt-masks: the asked classes' masks, lifted by the predicted "
                         "depth, mark target cells on the map the policy reads")
    ev.add_argument("--target-evidence", action="store_true",
                    help="escape / gt-masks: the memory's own lifted evidence of the asked "
                         "classes marks target cells too (a checkpoint with lift)")
    ev.add_argument("--nav-max", action="store_true",
                    help="escape / gt-masks: navigable cells and obstacles from the map read "
                         "without lift_share's share, targets with it (a checkpoint with "
                         "lift_share)")
    ev.add_argument("--instructions", default="steps", choices=("steps", "goal"))
    ev.add_argument("--language", default="parser", choices=("parser", "oracle"))
    ev.add_argument("--no-aep", action="store_true",
                    help="no reactive local monitor preemption (the paper's w/o AEP)")
    ev.add_argument("--seed", type=int, default=0, help="the exploration seed")
    ev.add_argument("--out", default=None, help="output folder (default runs/evaluate/<config>)")
    ev.add_argument("--resume", action="store_true", help="skip the episodes already in --out")
    ev.add_argument("--reuse", default=None, metavar="DIR",
                    help="take the lines of these episodes from a run of the same "
                         "configuration on more episodes (only the rest are run)")
    ev.add_argument("--shard", default="0/1", metavar="I/N", help="run the I-th of N parts")
    ev.add_argument("--video", default=None, metavar="DIR", help="write an MP4 per episode")
    ev.add_argument("--perception-dir", default=None, help="perception checkpoint folder")
    ev.add_argument("--monitor-dir", default=None, help="monitor checkpoint folder")
    ev.add_argument("--parser-dir", default=None, help="parser folder (default: shipped)")
    ev.add_argument("--expert", action="store_true",
                    help="instead of the agent: the full-knowledge expert on the same episodes")
    ev.add_argument("--policy-set", action="append", metavar="KEY=VALUE",
                    help="override a field of the agent's PolicyConfig (repeatable)")
    ev.add_argument("--json", action="store_true", help="print JSON lines")
    ev.set_defaults(fn=cmd_evaluate)

    ex = sub.add_parser("expert", help="the full-knowledge expert planner")
    _data_args(ex)
    ex.add_argument("--procedural", type=int, default=0,
                    help="also solve this many procedural episodes (--limit 0: only those)")
    ex.add_argument("--stride", type=int, default=1,
                    help="every N-th trajectory (the files are grouped by task type)")
    ex.add_argument("--instances", choices=("alfred", "nearest"), default="alfred",
                    help="which instances to use: those ALFRED's expert used, first (compares "
                         "routes with L*), or the expert's own (nearest by path cost)")
    ex.add_argument("--near-weight", type=float, default=None,
                    help="on ALFRED episodes, the steps a pose 0.25 m farther from the target "
                         "costs (default planner.NEAR_WEIGHT, fitted on train; 0: the pose "
                         "cheapest to reach)")
    ex.set_defaults(fn=cmd_expert)

    pa = sub.add_parser("parse", help="parse an instruction into task parameters and subgoals")
    pa.add_argument("text")
    pa.add_argument("--step", action="append", help="a step-by-step instruction (repeatable)")
    pa.add_argument("--json", action="store_true")
    pa.add_argument("--parser-dir", default=None, help="trained parser files (default: shipped)")
    pa.set_defaults(fn=cmd_parse)

    ev = sub.add_parser("eval", help="evaluate a component").add_subparsers(dest="cmd",
                                                                           required=True)
    ep = ev.add_parser("parser", help="instruction-parser accuracy (both modes by default)")
    _data_args(ep)
    ep.add_argument("--goal-only", action="store_true", help="only the goal-only mode")
    ep.add_argument("--with-steps", action="store_true", help="only the goal+steps mode")
    ep.add_argument("--parser-dir", default=None)
    ep.set_defaults(fn=cmd_eval_parser)
    et = ev.add_parser("templates", help="subgoal templates against the expert plans")
    _data_args(et, "train")
    et.set_defaults(fn=cmd_eval_templates)
    epc = ev.add_parser("perception", help="map mIoU, image mIoU and monitor precision/recall")
    _data_args(epc, limit_default=PERCEPTION_TRAJECTORIES)
    epc.add_argument("--perception", default="escape", choices=("escape", "film"),
                     help="how the checkpoint maps: ESCAPE's memory, or the FILM-style "
                          "depth-projection of its 2D semantics and depth head")
    epc.add_argument("--perception-dir", default=None,
                     help="perception checkpoint folder (default: shipped)")
    epc.add_argument("--monitor", default=None,
                     help="params folder (default: shipped; 'none' skips the monitor)")
    epc.add_argument("--frames", type=int, default=32, help="frames scanned per trajectory")
    epc.add_argument("--control", default="none", choices=("none", "black", "shift"),
                     help="score the same model on black frames or with its grid origin "
                          "shifted by random whole cells: what it gets without seeing")
    epc.set_defaults(fn=cmd_eval_perception)

    tr = sub.add_parser("train", help="train a component").add_subparsers(dest="cmd",
                                                                         required=True)
    tp = tr.add_parser("parser", help="train the instruction parser from scratch")
    tp.add_argument("--out", default=None, help="folder to write the trained parser to")
    tp.add_argument("--check", default=None, metavar="DIR",
                    help="instead of training: say whether DIR's parser matches what today's "
                         "recipe would train (by config and data; no retraining)")
    tp.add_argument("--data", default=None, help="training trajectories (default: vendored train)")
    tp.add_argument("--seed", type=int, default=0)
    tp.add_argument("--only", action="append", metavar="NAME",
                    help="train only this part of the recipe (repeatable): '.' the two-mode "
                         "parser, member_1, member_2, goal, goal_1 .. goal_5")
    tp.set_defaults(fn=cmd_train_parser)
    for name, fn, what in (
            ("perception", cmd_train_perception, "the perception model"),
            ("film", cmd_train_film, "the FILM-style baseline's 2D semantic and depth heads "
                                     "(image objective) and export it"),
            ("monitor", cmd_train_monitor, "the monitor")):
        t = tr.add_parser(name, help=f"train {what} on a collected dataset")
        t.add_argument("--preset", default="cpu", help="tiny, cpu or paper")
        t.add_argument("--data", required=True, help="dataset folder (escape alfred collect)")
        t.add_argument("--workdir", required=True)
        t.add_argument("--resume", action="store_true", help="continue from the last checkpoint")
        t.add_argument("--stop-after", type=int, default=None, metavar="STEP",
                       help="end after this step (checkpointed) although the schedule runs on")
        t.add_argument("--set", action="append", metavar="KEY=VALUE",
                       help="override a config field (repeatable)")
        if name != "monitor":
            t.add_argument("--map-set", action="append", metavar="KEY=VALUE",
                           help="override a field of the mapping preset (repeatable)")
        if name == "film":
            t.add_argument("--export", default=None, metavar="DIR",
                           help="where to export the trained parameters (default WORKDIR/export)")
        if name == "monitor":
            t.add_argument("--perception", default=None,
                           help="perception params folder whose maps feed the monitor "
                                "(default: shipped)")
        t.set_defaults(fn=fn)
    return ap


CACHE_ENV = "ESCAPE_COMPILE_CACHE"   # a folder for JAX's compilation cache, or "off"


def compile_cache_dir() -> Path | None:
    """Where `escape` keeps JAX's persistent compilation cache: $ESCAPE_COMPILE_CACHE, else
    $XDG_CACHE_HOME/escape_jax/jax (~/.cache/... by default), per user; None when the
    variable says "off" (or "0"). A cached compile is read back instead of redone, so a
    command's second start skips most of its compile time."""
    value = os.environ.get(CACHE_ENV, "")
    if value.lower() in ("off", "0", "no", "false"):
        return None
    if value:
        return Path(value).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "escape_jax" / "jax"


def _use_compile_cache() -> None:
    folder = compile_cache_dir()
    if folder is None:
        return
    import jax

    jax.config.update("jax_compilation_cache_dir", str(folder))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    _use_compile_cache()
    try:
        return int(args.fn(args) or 0)
    except (UserError, FileNotFoundError) as e:     # bad input; anything else is a bug
        print(f"escape: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())

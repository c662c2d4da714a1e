"""The `escape` command: thin argument parsing over importable functions.

Every subcommand that reports a figure takes `--json` and then prints one JSON object per line
with at least `name`, `value` and `unit`. Heavy modules are imported inside the handlers so
`escape --help` stays instant.
"""

from __future__ import annotations

import argparse
import json
import sys


def _data_args(p: argparse.ArgumentParser, split_default: str = "valid_seen") -> None:
    p.add_argument("--data", default=None,
                   help="a .jsonl.gz of trajectories or an ALFRED json_2.1.0/<split> folder "
                        "(default: the vendored copy)")
    p.add_argument("--layouts", default=None, help="folder of FloorPlanN-*.json layouts "
                   "(default: the vendored copy)")
    p.add_argument("--split", default=split_default,
                   help="train, valid_seen or dev_unseen (ignored with --data)")
    p.add_argument("--limit", type=int, default=None, help="at most this many trajectories")
    p.add_argument("--json", action="store_true", help="print JSON lines")


def _print_json(lines) -> None:
    for line in lines:
        print(json.dumps(line), flush=True)


# -- sim ----------------------------------------------------------------------------------
def cmd_sim_render(a) -> int:
    from escape_jax.config import SimConfig
    from escape_jax.sim.catalog import load_scene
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

    return build_all(data=a.data, layouts=a.layouts, out=a.out, split=a.split, limit=a.limit,
                     as_json=a.json)


def cmd_alfred_replay(a) -> int:
    from escape_jax.alfred.replay import main as replay_main

    return replay_main(data=a.data, layouts=a.layouts, split=a.split, limit=a.limit,
                       as_json=a.json)


def cmd_expert(a) -> int:
    from escape_jax.expert.run import main as expert_main

    return expert_main(data=a.data, layouts=a.layouts, split=a.split, limit=a.limit,
                       as_json=a.json, procedural=a.procedural)


# -- language -----------------------------------------------------------------------------
def cmd_parse(a) -> int:
    from escape_jax.language import cli_parse

    return cli_parse(a.text, steps=a.step or None, as_json=a.json)


def cmd_eval_parser(a) -> int:
    from escape_jax.language.evaluate import main as eval_main

    return eval_main(split=a.split, data=a.data, goal_only=a.goal_only, as_json=a.json,
                     limit=a.limit)


def cmd_train_parser(a) -> int:
    from escape_jax.language.train import main as train_main

    return train_main(out=a.out, seed=a.seed, epochs=a.epochs)


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="escape", description=__doc__.split("\n")[0])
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
    rp.set_defaults(fn=cmd_alfred_replay)

    ex = sub.add_parser("expert", help="the full-knowledge expert planner")
    _data_args(ex)
    ex.add_argument("--procedural", type=int, default=0,
                    help="also solve this many procedural episodes")
    ex.set_defaults(fn=cmd_expert)

    pa = sub.add_parser("parse", help="parse an instruction into task parameters and subgoals")
    pa.add_argument("text")
    pa.add_argument("--step", action="append", help="a step-by-step instruction (repeatable)")
    pa.add_argument("--json", action="store_true")
    pa.set_defaults(fn=cmd_parse)

    ev = sub.add_parser("eval", help="evaluate a component").add_subparsers(dest="cmd",
                                                                           required=True)
    ep = ev.add_parser("parser", help="instruction-parser accuracy")
    _data_args(ep)
    ep.add_argument("--goal-only", action="store_true")
    ep.set_defaults(fn=cmd_eval_parser)

    tr = sub.add_parser("train", help="train a component").add_subparsers(dest="cmd",
                                                                         required=True)
    tp = tr.add_parser("parser", help="train the instruction parser from scratch")
    tp.add_argument("--out", default=None, help="where to write the weights (default: the "
                                                "package's shipped copy)")
    tp.add_argument("--seed", type=int, default=0)
    tp.add_argument("--epochs", type=int, default=None)
    tp.set_defaults(fn=cmd_train_parser)
    return ap


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.fn(args) or 0)
    except (ValueError, FileNotFoundError, KeyError) as e:
        print(f"escape: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())

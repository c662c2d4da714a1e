"""Parser accuracy over ALFRED episodes: per field and all fields at once (exact match).

Each (trajectory, annotation) pair is one episode. A parse is compared with the trajectory's
own `task_type` and `pddl_params` exactly as ALFRED stores them: object_target as the base type
(the slicing is the separate bool object_sliced), '' where a field does not apply, toggle_target
DeskLamp vs FloorLamp. `exact_match` needs all six fields right. FILM's anchor figures count
task type, object, parent, movable receptacle and sliced but not the toggle target (FILM
hard-codes the lamp), so `exact_match_no_toggle` is the figure to compare with them.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from escape_jax.alfred.data import episodes, load_trajectories, source_name
from escape_jax.errors import UserError
from escape_jax.language.bundle import ParserBundle, shipped
from escape_jax.language.labels import FIELDS, field_values

# FILM's BERT pipeline on valid_seen (peers.md 1.1): all arguments right.
FILM_ANCHOR = {"goal+steps": 0.895, "goal": 0.815}


def evaluate(split: str = "valid_seen", data: str | Path | None = None, goal_only: bool = False,
             bundle: ParserBundle | None = None, limit: int | None = None) -> dict:
    """Per-field accuracy and exact match of the parser on the episodes of a split."""
    mode = "goal" if goal_only else "goal+steps"
    bundle = bundle or shipped(mode)
    eps = episodes(load_trajectories(split, data, limit))
    if not eps:
        raise UserError(f"{source_name(split, data)}: no annotated episodes to evaluate")
    preds, probs = bundle.predict([e.goal for e in eps],
                                  [None if goal_only else e.steps for e in eps])
    truth = [field_values(e.task_type, e.pddl_params) for e in eps]
    right = np.array([[p[f] == t[f] for f in FIELDS] for p, t in zip(preds, truth)])
    no_toggle = [i for i, f in enumerate(FIELDS) if f != "toggle_target"]
    per_type = {}
    for tt in sorted({t["task_type"] for t in truth}):
        rows = [i for i, t in enumerate(truth) if t["task_type"] == tt]
        per_type[tt] = float(right[rows].all(1).mean())
    return {
        "split": source_name(split, data), "mode": mode, "episodes": len(eps),
        "exact_match": float(right.all(1).mean()),
        "exact_match_no_toggle": float(right[:, no_toggle].all(1).mean()),
        "field_accuracy": {f: float(right[:, i].mean()) for i, f in enumerate(FIELDS)},
        "exact_match_by_task_type": per_type,
        "mean_confidence": float(np.mean(probs)),
        "film_anchor_valid_seen": FILM_ANCHOR[mode],
    }


def json_lines(result: dict) -> list[str]:
    """The result as the project's JSON lines (name, split, mode, value, unit)."""
    base = {"split": result["split"], "mode": result["mode"]}
    lines = [dict(name="parser_exact_match", value=result["exact_match"], unit="fraction", **base),
             dict(name="parser_exact_match_no_toggle", value=result["exact_match_no_toggle"],
                  unit="fraction", **base)]
    for f, v in result["field_accuracy"].items():
        lines.append(dict(name=f"parser_accuracy_{f}", value=v, unit="fraction", **base))
    for t, v in result["exact_match_by_task_type"].items():
        lines.append(dict(name="parser_exact_match_by_task_type", task_type=t, value=v,
                          unit="fraction", **base))
    lines.append(dict(name="parser_episodes", value=result["episodes"], unit="count", **base))
    return [json.dumps(x) for x in lines]


def cli_evaluate(split: str = "valid_seen", data: str | None = None, goal_only: bool | None = None,
                 as_json: bool = True, parser_dir: str | None = None,
                 limit: int | None = None) -> int:
    """`escape eval parser`: both modes unless goal_only is given; prints JSON lines or a table."""
    modes = [goal_only] if goal_only is not None else [False, True]
    for g in modes:
        bundle = shipped("goal" if g else "goal+steps", parser_dir)
        r = evaluate(split, data, goal_only=g, bundle=bundle, limit=limit)
        if as_json:
            print("\n".join(json_lines(r)))
        else:
            fa = " ".join(f"{f}={v:.3f}" for f, v in r["field_accuracy"].items())
            print(f"{r['split']} [{r['mode']}] {r['episodes']} episodes: exact "
                  f"{r['exact_match']:.4f} (no toggle {r['exact_match_no_toggle']:.4f}; FILM "
                  f"valid_seen {r['film_anchor_valid_seen']:.3f}) {fa}")
    return 0

"""Two `escape evaluate` runs compared episode by episode (the lines of the same episode ids).

    python experiments/pair.py RUN_A RUN_B [--json]

RUN is a run folder (its episodes*.jsonl) or one JSONL file (docs/runs/lines/*.jsonl). Prints
the episodes both hold, how many took the same actions, the successes of each, those B gained
and lost against A with the exact two-sided sign test over them, and the mean goal-condition
difference: on 20-40 episodes one success is 0.025-0.05 of SR, so a change of SR is read from
the gained / lost pair, not from the two rates.

The sign test takes episodes as independent; episodes of one floor plan share a house (its
layout, objects and the places the map gets wrong), so it also prints the gained / lost pair
per floor plan and an exact sign-flip test over the floor plans' totals (each house's
gained - lost may flip sign under no change): with K houses its p cannot fall below 2 / 2^K,
so a run over three houses cannot show a difference however many episodes it holds.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
from collections import defaultdict
from pathlib import Path


def lines(path: str) -> dict[str, dict]:
    p = Path(path)
    files = [p] if p.is_file() else sorted(p.glob("episodes*.jsonl"))
    if not files:
        raise SystemExit(f"{path}: no episode lines (a run folder or a .jsonl file)")
    out = {}
    for f in files:
        for ln in f.read_text().splitlines():
            if ln.strip():
                d = json.loads(ln)
                out[d["id"]] = d
    return out


def sign_test(gained: int, lost: int) -> float:
    """Two-sided exact binomial p of `gained` against `lost` under no change."""
    n = gained + lost
    if n == 0:
        return 1.0
    k = min(gained, lost)
    tail = sum(math.comb(n, i) for i in range(k + 1)) / 2 ** n
    return min(1.0, 2 * tail)


def sign_flip_test(diffs: list[int]) -> float:
    """Two-sided exact p that per-cluster differences this far from zero arise when each
    cluster's sign is a coin flip (the sign test over clusters, weighted by their size)."""
    if not any(diffs):
        return 1.0
    obs = abs(sum(diffs))
    flips = list(itertools.product((1, -1), repeat=len(diffs)))
    return sum(abs(sum(s * d for s, d in zip(f, diffs))) >= obs for f in flips) / len(flips)


def by_floor_plan(a: dict[str, dict], b: dict[str, dict], ids: list[str]) -> dict[str, dict]:
    out: dict[str, dict] = defaultdict(lambda: {"episodes": 0, "success_a": 0, "success_b": 0,
                                                "gained": 0, "lost": 0})
    for i in ids:
        r = out[b[i].get("floor_plan", "?")]
        sa, sb = bool(a[i]["success"]), bool(b[i]["success"])
        r["episodes"] += 1
        r["success_a"] += sa
        r["success_b"] += sb
        r["gained"] += sb and not sa
        r["lost"] += sa and not sb
    return dict(sorted(out.items()))


def compare(a: dict[str, dict], b: dict[str, dict]) -> dict:
    ids = sorted(set(a) & set(b))
    if not ids:
        raise SystemExit("the two runs share no episode")
    gained = [i for i in ids if b[i]["success"] and not a[i]["success"]]
    lost = [i for i in ids if a[i]["success"] and not b[i]["success"]]
    gc = [b[i]["goal_satisfied"] / b[i]["goal_total"] - a[i]["goal_satisfied"] / a[i]["goal_total"]
          for i in ids]
    plans = by_floor_plan(a, b, ids)
    return {"episodes": len(ids),
            "same_actions": sum(a[i]["actions"] == b[i]["actions"] for i in ids),
            "success_a": sum(bool(a[i]["success"]) for i in ids),
            "success_b": sum(bool(b[i]["success"]) for i in ids),
            "gained": len(gained), "lost": len(lost), "sign_p": sign_test(len(gained), len(lost)),
            "gc_diff": sum(gc) / len(ids),
            "steps_a": sum(a[i]["steps"] for i in ids) / len(ids),
            "steps_b": sum(b[i]["steps"] for i in ids) / len(ids),
            "floor_plans": plans,
            "floor_plan_p": sign_flip_test([r["gained"] - r["lost"] for r in plans.values()]),
            "gained_ids": gained, "lost_ids": lost}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("a")
    ap.add_argument("b")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    r = compare(lines(args.a), lines(args.b))
    if args.json:
        print(json.dumps(r))
        return
    print(f"{r['episodes']} episodes in both, {r['same_actions']} with the same actions; "
          f"successes A {r['success_a']}, B {r['success_b']}: B gained {r['gained']}, lost "
          f"{r['lost']} (sign test p = {r['sign_p']:.3f}); GC B - A {r['gc_diff']:+.3f}; "
          f"steps/episode {r['steps_a']:.0f} -> {r['steps_b']:.0f}")
    plans = r["floor_plans"]
    print(f"over {len(plans)} floor plans (sign-flip test over them p = {r['floor_plan_p']:.3f}):")
    for name, q in plans.items():
        print(f"  {name}: {q['episodes']} episodes, A {q['success_a']}, B {q['success_b']} "
              f"(gained {q['gained']}, lost {q['lost']})")


if __name__ == "__main__":
    main()

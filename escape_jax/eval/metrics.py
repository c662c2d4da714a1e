"""ALFRED's episode metrics, aggregated exactly as its evaluator (`models/eval/eval_task.py`,
`get_metrics`) does.

Per episode with expert length L* and t agent steps (Stop excluded):
    s_spl  = success * min(1, L*/t)          pc_spl = (s/ts) * min(1, L*/t)
Over N episodes:
    SR    = #successes / N
    GC    = sum(s) / sum(ts)                 (a micro-average over conditions)
    PLWSR = sum(s_spl * L*) / sum(L*)        PLWGC = sum(pc_spl * L*) / sum(L*)
An episode with t = 0 (Stop first) is not logged, as in ALFRED, where the division raises.
"""

from __future__ import annotations

import dataclasses
from collections import defaultdict
from typing import Iterable


@dataclasses.dataclass(frozen=True)
class EpisodeResult:
    task_type: str
    success: bool
    satisfied: int      # s: goal conditions met at the end
    total: int          # ts
    steps: int          # t
    expert_length: int  # L*

    def __post_init__(self):
        if self.total <= 0 or not 0 <= self.satisfied <= self.total:
            raise ValueError(f"goal conditions must satisfy 0 <= s <= ts, ts > 0; got "
                             f"s={self.satisfied}, ts={self.total}")
        if self.expert_length <= 0 or self.steps < 0:
            raise ValueError(f"need L* > 0 and t >= 0; got L*={self.expert_length}, t={self.steps}")
        if self.success != (self.satisfied == self.total):
            raise ValueError("success must be s == ts")


def aggregate(results: Iterable[EpisodeResult]) -> dict[str, float]:
    """SR, GC, PLWSR and PLWGC over the logged episodes, and their count."""
    logged = [r for r in results if r.steps > 0]
    if not logged:
        return {"sr": 0.0, "gc": 0.0, "plwsr": 0.0, "plwgc": 0.0, "n": 0}
    weight = lambda r: min(1.0, r.expert_length / r.steps)  # noqa: E731
    sum_l = sum(r.expert_length for r in logged)
    return {
        "sr": sum(r.success for r in logged) / len(logged),
        "gc": sum(r.satisfied for r in logged) / sum(r.total for r in logged),
        "plwsr": sum(r.success * weight(r) * r.expert_length for r in logged) / sum_l,
        "plwgc": sum((r.satisfied / r.total) * weight(r) * r.expert_length for r in logged) / sum_l,
        "n": len(logged),
    }


def aggregate_by_type(results: Iterable[EpisodeResult]) -> dict[str, dict[str, float]]:
    """`aggregate` overall ("all") and for each task type."""
    results = list(results)
    groups: dict[str, list[EpisodeResult]] = defaultdict(list)
    for r in results:
        groups[r.task_type].append(r)
    out = {"all": aggregate(results)}
    out.update({k: aggregate(v) for k, v in sorted(groups.items())})
    return out

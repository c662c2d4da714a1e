"""`parse(text, steps)`: an instruction to ALFRED parameters, a confidence and the subgoals.

The entry point the agent and the `escape parse` command use. Input the goal ("Put a washed
apple in the fridge.") and, when available, the step-by-step instructions; without steps the
parser runs in the paper's goal-only mode. Empty text, or text in which the parser knows no
word at all, raises ValueError with a message meant to be shown to the user as it is. A parse
whose confidence is under `UNDERSTOOD` is returned with `understood` False: `escape parse` then
says it did not understand rather than acting on a guess.
"""

from __future__ import annotations

import dataclasses
import json
import sys
from typing import Sequence

import numpy as np

from escape_jax.errors import UserError
from escape_jax.language.bundle import ParserBundle, ParserFileError, shipped
from escape_jax.language.templates import Subgoal, expand
from escape_jax.language.tokenizer import SPECIALS, UNK

LOW_CONFIDENCE = 0.5
# The confidence floor of a parse. Measured 2026-12-18 with the shipped parsers: of the 2,880
# valid_seen and dev_unseen parses (both modes) the 10 under 0.02 were all wrong and none of
# the right ones was under it; gibberish with one known word ("asdkjh qwe zzzz", "go away",
# "open") scores 0.0002 to 0.018.
UNDERSTOOD = 0.02


@dataclasses.dataclass(frozen=True)
class Parse:
    """ALFRED's internal parameters for one instruction (pddl_params fields) and what follows."""

    task_type: str
    object_target: str
    parent_target: str
    mrecep_target: str
    toggle_target: str
    object_sliced: bool
    confidence: float  # the parser's joint probability of all six fields
    subgoals: tuple[Subgoal, ...]
    mode: str  # "goal" or "goal+steps"
    remembered: int = 0  # training goals with exactly these words (goal-only mode, memory.py)

    @property
    def understood(self) -> bool:
        """Whether the parser is confident enough for the parse to be acted on."""
        return self.confidence >= UNDERSTOOD

    @property
    def pddl_params(self) -> dict:
        return {"object_target": self.object_target, "parent_target": self.parent_target,
                "mrecep_target": self.mrecep_target, "toggle_target": self.toggle_target,
                "object_sliced": self.object_sliced}

    def to_json(self) -> dict:
        return {"task_type": self.task_type, **self.pddl_params, "confidence": self.confidence,
                "understood": self.understood, "mode": self.mode, "remembered": self.remembered,
                "subgoals": [{"action": g.action, "target": g.target} for g in self.subgoals]}


def _clean_steps(steps) -> list[str] | None:
    if steps is None:
        return None
    if isinstance(steps, str):
        steps = steps.splitlines()
    out = [s for s in (str(x).strip() for x in steps) if s]
    return out or None


def _check(bundle: ParserBundle, text: str, steps: list[str] | None) -> None:
    if not isinstance(text, str):
        raise UserError(f"the instruction must be text, got {type(text).__name__}")
    if not text.strip():
        raise UserError("empty instruction: give the goal, e.g. \"Put a clean mug in the "
                         "coffee machine.\"")
    known = [t for t in bundle.tokenizer.tokens(" ".join([text] + (steps or [])))
             if t != UNK and t not in SPECIALS]
    if not known:
        raise UserError(f"cannot parse {text!r}: none of its words is known to the parser "
                         f"(it understands English household instructions such as \"Put a "
                         f"washed apple in the fridge.\")")


def parse_many(texts: Sequence[str], steps: Sequence[Sequence[str] | None] | None = None,
               bundle: ParserBundle | None = None, parser_dir: str | None = None) -> list[Parse]:
    """Batched `parse`. Without `bundle`, each input mode uses its own parser from parser_dir
    (default: the shipped one; see bundle.folder_for)."""
    steps = [None] * len(texts) if steps is None else [_clean_steps(s) for s in steps]
    if len(steps) != len(texts):
        raise ValueError(f"{len(texts)} goals but {len(steps)} step lists")
    out: list[Parse | None] = [None] * len(texts)
    for mode in ("goal", "goal+steps"):
        rows = [i for i, s in enumerate(steps) if (s is None) == (mode == "goal")]
        if not rows:
            continue
        b = bundle or shipped(mode, parser_dir)
        for i in rows:
            _check(b, texts[i], steps[i])
        values, probs = b.predict([texts[i] for i in rows], [steps[i] for i in rows])
        seen = (b.remembered([texts[i] for i in rows]) if mode == "goal"
                else np.zeros(len(rows), np.int64))
        for i, v, p, n in zip(rows, values, probs, seen):
            sliced = v["object_sliced"] == "1"
            subgoals = expand(v["task_type"], v["object_target"], v["parent_target"],
                              v["mrecep_target"], v["toggle_target"], sliced)
            out[i] = Parse(v["task_type"], v["object_target"], v["parent_target"],
                           v["mrecep_target"], v["toggle_target"], sliced, float(p), subgoals,
                           mode, int(n))
    return out


def parse(text: str, steps: Sequence[str] | str | None = None,
          bundle: ParserBundle | None = None, parser_dir: str | None = None) -> Parse:
    """Parse one goal (and optional step-by-step instructions, a list or newline-separated)."""
    return parse_many([text], [steps], bundle, parser_dir)[0]


def format_parse(p: Parse) -> str:
    lines = [f"task type      {p.task_type}",
             f"object         {p.object_target}{' (sliced)' if p.object_sliced else ''}",
             f"parent         {p.parent_target or '-'}",
             f"movable recep  {p.mrecep_target or '-'}",
             f"toggle         {p.toggle_target or '-'}",
             f"confidence     {p.confidence:.3f}"
             + ("  (low: the instruction may be ambiguous)" if p.confidence < LOW_CONFIDENCE
                else ""),
             f"mode           {p.mode}"]
    if p.remembered:
        lines.append(f"remembered     the words of {p.remembered} training goal(s): their "
                     f"labels weigh in")
    lines.append("subgoals")
    lines += [f"  {i + 1:2d}. {g}" for i, g in enumerate(p.subgoals)]
    return "\n".join(lines)


def cli_parse(text: str, steps: Sequence[str] | str | None = None, as_json: bool = False,
              parser_dir: str | None = None) -> int:
    """`escape parse "TEXT" [--step S]... [--json]`: prints the parse; exit code 0, 1 when the
    parser did not understand (a message on stderr; with --json the parse, flagged, on stdout),
    or 2 with a message on stderr for bad input or unusable parser files."""
    try:
        p = parse(text, steps, parser_dir=parser_dir)
    except (ValueError, ParserFileError) as e:
        print(f"escape parse: {e}", file=sys.stderr)
        return 2
    if as_json:
        print(json.dumps(p.to_json()))
    elif p.understood:
        print(format_parse(p))
    if not p.understood:
        print(f"escape parse: did not understand {text!r} (confidence {p.confidence:.4f}, "
              f"under {UNDERSTOOD}); say what to do with which object, e.g. \"Put a washed "
              f"apple in the fridge.\"", file=sys.stderr)
        return 1
    return 0

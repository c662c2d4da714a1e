"""The parser's output fields, their label spaces, and the task-type constraints between them.

The fields are exactly ALFRED's: the trajectory's `task_type` plus its `pddl_params`
(object_target as the base type even when sliced, '' where a field does not apply). Each
argument field classifies over the values seen in training ('' included). Which values a field
may take depends on the task type (a look task has no parent, only a stack task has a movable
receptacle, only the look task toggles a lamp, only five objects are ever sliced); those
allowed sets are read from the training data and enforced when decoding, jointly over the task
type, so that a parse is always a combination ALFRED could have generated.
"""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp
import numpy as np

from escape_jax.categories import TASK_TYPES

ARG_FIELDS = ("object_target", "parent_target", "mrecep_target", "toggle_target",
              "object_sliced")
FIELDS = ("task_type",) + ARG_FIELDS
NEG = -1e9  # log-score of a forbidden value


def field_values(task_type: str, pddl_params: dict) -> dict[str, str]:
    """The labels of one trajectory as strings (object_sliced as '0' / '1')."""
    p = pddl_params or {}
    out = {"task_type": task_type or ""}
    for f in ARG_FIELDS[:-1]:
        v = p.get(f, "")
        out[f] = "" if v is None else str(v)
    out["object_sliced"] = "1" if bool(p.get("object_sliced", False)) else "0"
    return out


@dataclasses.dataclass(frozen=True)
class LabelSpace:
    """The values of each field and, per task type, which of them are allowed.

    allowed[field] is a (7, n_values) bool array; sliceable[o] says object o may be sliced.
    """

    values: dict[str, tuple[str, ...]]
    allowed: dict[str, np.ndarray] = dataclasses.field(compare=False)
    sliceable: np.ndarray = dataclasses.field(compare=False)

    def __post_init__(self):
        if tuple(self.values) != FIELDS:
            raise ValueError(f"label space fields must be {FIELDS}, got {tuple(self.values)}")
        if self.values["object_sliced"] != ("0", "1"):
            raise ValueError("label space: object_sliced values must be ('0', '1')")
        if self.values["task_type"] != TASK_TYPES:
            raise ValueError("label space task types differ from categories.TASK_TYPES")

    def sizes(self) -> dict[str, int]:
        return {f: len(v) for f, v in self.values.items()}

    def index(self, field: str, value: str) -> int:
        """Index of a value, or -1 for a value never seen in training (always wrong)."""
        try:
            return self.values[field].index(value)
        except ValueError:
            return -1

    def encode(self, labels: dict[str, str]) -> dict[str, int]:
        return {f: self.index(f, labels[f]) for f in FIELDS}

    def to_json(self) -> dict:
        return {"values": {f: list(v) for f, v in self.values.items()},
                "allowed": {f: a.astype(int).tolist() for f, a in self.allowed.items()},
                "sliceable": self.sliceable.astype(int).tolist()}

    @classmethod
    def from_json(cls, obj: dict) -> "LabelSpace":
        try:
            values = {f: tuple(obj["values"][f]) for f in FIELDS}
            allowed = {f: np.asarray(obj["allowed"][f], bool) for f in ARG_FIELDS}
            sliceable = np.asarray(obj["sliceable"], bool)
        except (KeyError, TypeError) as e:
            raise ValueError(f"not a label-space description (missing {e})") from None
        for f in ARG_FIELDS:
            if allowed[f].shape != (len(TASK_TYPES), len(values[f])):
                raise ValueError(f"label space: allowed[{f}] has shape {allowed[f].shape}")
        if sliceable.shape != (len(values["object_target"]),):
            raise ValueError("label space: sliceable has the wrong length")
        return cls(values, allowed, sliceable)


def build_label_space(examples: list[dict[str, str]]) -> LabelSpace:
    """Label values (sorted, '' first) and constraints from training labels (field_values)."""
    if not examples:
        raise ValueError("no training labels to build the label space from")
    values = {"task_type": TASK_TYPES}
    for f in ARG_FIELDS:
        values[f] = tuple(sorted({e[f] for e in examples} | ({"0", "1"} if f == "object_sliced"
                                                             else set())))
    allowed = {f: np.zeros((len(TASK_TYPES), len(values[f])), bool) for f in ARG_FIELDS}
    sliceable = np.zeros(len(values["object_target"]), bool)
    for e in examples:
        t = TASK_TYPES.index(e["task_type"])
        for f in ARG_FIELDS:
            allowed[f][t, values[f].index(e[f])] = True
        if e["object_sliced"] == "1":
            sliceable[values["object_target"].index(e["object_target"])] = True
    allowed["object_sliced"][:, values["object_sliced"].index("0")] = True
    return LabelSpace(values, allowed, sliceable)


def constrained_decode(space: LabelSpace, logp: dict[str, jnp.ndarray]):
    """Joint best (task type, arguments) under the allowed sets; jit- and batch-friendly.

    logp[field]: (B, n_field) log-probabilities. For each task type, each argument takes its
    best allowed value (sliced jointly with the object, since only some objects are sliced);
    the task type maximising the summed log-probability wins. Returns (indices per field (B,),
    joint log-probability (B,)).
    """
    def masked(f):  # (B, 7, n)
        return jnp.where(jnp.asarray(space.allowed[f])[None], logp[f][:, None, :], NEG)

    # Object and sliced together: (B, 7, n_obj, 2), value 1 of object_sliced is "sliced".
    obj = masked("object_target")
    sl = masked("object_sliced")  # (B, 7, 2)
    can_slice = jnp.asarray(space.sliceable)[None, None, :]
    pair = jnp.stack([obj + sl[..., :1], jnp.where(can_slice, obj + sl[..., 1:], NEG)], -1)
    pair_flat = pair.reshape(pair.shape[:2] + (-1,))
    best_pair = jnp.argmax(pair_flat, -1)  # (B, 7)
    score = logp["task_type"] + jnp.max(pair_flat, -1)
    best = {}
    for f in ("parent_target", "mrecep_target", "toggle_target"):
        m = masked(f)
        best[f] = jnp.argmax(m, -1)
        score = score + jnp.max(m, -1)
    t = jnp.argmax(score, -1)
    take = lambda a: jnp.take_along_axis(a, t[:, None], 1)[:, 0]
    bp = take(best_pair)
    out = {"task_type": t, "object_target": bp // 2, "object_sliced": bp % 2}
    for f in best:
        out[f] = take(best[f])
    return out, take(score)

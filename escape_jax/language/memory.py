"""Training goals remembered word for word: a label prior for a goal already seen in training.

ALFRED's seen scenes repeat tasks (98% of valid_seen trajectories have a train trajectory with
the same task type, arguments and floor plan) and annotators often word a goal identically
("Put a cup in the sink."), while the labels behind such a goal can depend on the scene (a
candle put "by the bathtub" sits on a CounterTop in some rooms). Where a goal's token ids equal
those of training goals, the goal-only ensemble adds `weight * log(frequency + floor)` of those
goals' labels, per field, to its log-probabilities before the constrained decoding: a
nearest-neighbour prior at distance zero. Other goals are untouched. `weight` and `floor` were
chosen on a held-out split of train trajectories in seen scenes
(`experiments/parser_memory.py`).

File: `goal_memory.npz` beside the parser's `meta.json` (the token ids and label indices of
every training goal; the tokenizer and label space they index are fingerprinted).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from pathlib import Path
from typing import Sequence

import numpy as np

from escape_jax.language.labels import FIELDS, LabelSpace, field_values
from escape_jax.language.tokenizer import PAD_ID, Tokenizer

MEMORY_FILE = "goal_memory.npz"
WEIGHT, FLOOR = 0.1, 0.01  # chosen on a held-out seen split (experiments/parser_memory.py)


class MemoryFileError(RuntimeError):
    """The goal memory file cannot be used with this parser."""


def fingerprint(tokenizer: Tokenizer, space: LabelSpace) -> str:
    """sha256 of the vocabulary and label values the memory's indices refer to."""
    blob = json.dumps([tokenizer.vocab, [space.values[f] for f in FIELDS]])
    return hashlib.sha256(blob.encode()).hexdigest()


def _key(row: np.ndarray) -> bytes:
    row = np.asarray(row, np.int32)
    nz = np.flatnonzero(row != PAD_ID)
    return row[:nz[-1] + 1 if len(nz) else 0].tobytes()


@dataclasses.dataclass(frozen=True)
class GoalMemory:
    """token ids of a goal (bytes of its int32 row without padding) -> label indices (k, 6)."""

    table: dict[bytes, np.ndarray] = dataclasses.field(repr=False, compare=False)
    sizes: tuple[int, ...]
    fingerprint: str
    max_len: int  # the goals were encoded as the ensemble encodes them (cut at max_len)
    weight: float = WEIGHT
    floor: float = FLOOR

    def prior(self, ids: np.ndarray) -> dict[str, np.ndarray]:
        """For a batch of goal-only token ids (B, L): the log-prior per field (B, n_field),
        already scaled by `weight`, zero on rows no training goal matches (`matches`)."""
        ids = np.asarray(ids)
        out = {f: np.zeros((len(ids), n), np.float32) for f, n in zip(FIELDS, self.sizes)}
        for i, row in enumerate(ids):
            labels = self.table.get(_key(row))
            if labels is None:
                continue
            for j, f in enumerate(FIELDS):
                freq = np.bincount(labels[:, j], minlength=self.sizes[j]) / len(labels)
                out[f][i] = self.weight * np.log(freq + self.floor)
        return out

    def matches(self, ids: np.ndarray) -> np.ndarray:
        """How many training goals each row of goal-only token ids (B, L) equals (B,)."""
        return np.array([len(self.table.get(_key(r), ())) for r in np.asarray(ids)], np.int64)

    def save(self, folder: str | Path) -> Path:
        keys = list(self.table)
        rows = [np.frombuffer(k, np.int32) for k in keys]
        width = max((len(r) for r in rows), default=0)
        ids = np.full((len(rows), width), PAD_ID, np.int32)
        for i, r in enumerate(rows):
            ids[i, :len(r)] = r
        counts = np.array([len(self.table[k]) for k in keys], np.int32)
        labels = (np.concatenate([self.table[k] for k in keys]) if keys
                  else np.zeros((0, len(FIELDS)), np.int32))
        path = Path(folder) / MEMORY_FILE
        np.savez_compressed(path, ids=ids, counts=counts, labels=labels.astype(np.int32),
                            sizes=np.array(self.sizes, np.int32),
                            fingerprint=np.array(self.fingerprint),
                            max_len=np.int64(self.max_len),
                            weight=np.float64(self.weight), floor=np.float64(self.floor))
        return path


def build(goals: Sequence[str], labels: Sequence[dict[str, str]], tokenizer: Tokenizer,
          space: LabelSpace, max_len: int, weight: float = WEIGHT,
          floor: float = FLOOR) -> GoalMemory:
    """The memory of training goals (texts) and their labels (labels.field_values dicts)."""
    if len(goals) != len(labels):
        raise ValueError(f"{len(goals)} goals but {len(labels)} label sets")
    if weight < 0 or floor <= 0:
        raise ValueError(f"memory weight must be >= 0 and floor > 0, got {weight}, {floor}")
    grouped: dict[bytes, list] = {}
    for g, lab in zip(goals, labels):
        enc = space.encode(lab)
        grouped.setdefault(_key(tokenizer.encode_episode(g, None, max_len)), []).append(
            [enc[f] for f in FIELDS])
    table = {k: np.array(v, np.int32) for k, v in grouped.items()}
    return GoalMemory(table, tuple(space.sizes().values()), fingerprint(tokenizer, space),
                      max_len, weight, floor)


def from_episodes(eps, tokenizer: Tokenizer, space: LabelSpace, max_len: int,
                  **kw) -> GoalMemory:
    """The memory of ALFRED episodes' goals (alfred.data.Episode)."""
    return build([e.goal for e in eps], [field_values(e.task_type, e.pddl_params) for e in eps],
                 tokenizer, space, max_len, **kw)


def load(folder: str | Path, tokenizer: Tokenizer, space: LabelSpace) -> GoalMemory | None:
    """The memory saved in `folder` for this tokenizer and label space; None if the folder has
    none (a parser trained without one). A corrupt file, or one built for another vocabulary or
    label space, raises MemoryFileError."""
    path = Path(folder) / MEMORY_FILE
    if not path.exists():
        return None
    try:
        with np.load(path, allow_pickle=False) as z:
            ids, counts, labels = z["ids"], z["counts"], z["labels"]
            sizes = tuple(int(s) for s in z["sizes"])
            fp, weight, floor = str(z["fingerprint"]), float(z["weight"]), float(z["floor"])
            max_len = int(z["max_len"])
    except Exception as e:  # zip, pickle and key errors all mean an unusable file
        raise MemoryFileError(f"{path}: unreadable ({type(e).__name__}: {e})") from None
    if fp != fingerprint(tokenizer, space):
        raise MemoryFileError(f"{path}: built for another vocabulary or label space")
    if (sizes != tuple(space.sizes().values()) or labels.ndim != 2
            or labels.shape[1] != len(FIELDS) or counts.sum() != len(labels)
            or len(counts) != len(ids) or (labels < 0).any()
            or (labels >= np.array(sizes)).any() or (counts < 1).any()):
        raise MemoryFileError(f"{path}: inconsistent arrays (corrupt or edited)")
    starts = np.concatenate([[0], np.cumsum(counts)])
    return GoalMemory(dict(zip(_keys(ids), (labels[a:b] for a, b in zip(starts[:-1], starts[1:])))),
                      sizes, fp, max_len, weight, floor)


def _keys(ids: np.ndarray) -> list[bytes]:
    """`_key` of every row of `ids` (N, L), the padding found for all rows at once (17,000
    rows: 0.02 s against 0.15 s row by row)."""
    ids = np.ascontiguousarray(ids, np.int32)
    real = ids != PAD_ID
    ends = np.where(real.any(1), ids.shape[1] - np.argmax(real[:, ::-1], 1), 0)
    return [row[:n].tobytes() for row, n in zip(ids, ends.tolist())]

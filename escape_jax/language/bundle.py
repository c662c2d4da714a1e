"""A trained parser as one value (tokenizer + label space + config + params), its files and its
jitted batched prediction.

Files (escape_jax/data/parser/): `params.msgpack` (flax.serialization bytes of the params) and
`meta.json` (config, vocabulary, label space, the params' sha256, training figures).
Subfolders of the same form join it in an ensemble (`folder_for`): `member_*/` are more
parsers for the goal+steps mode (other seeds); `goal/` and `goal_*/` are goal-only
specialists, used with the main parser in the goal-only mode, which also reads the training
goals remembered in `goal_memory.npz` (memory.py). A missing, truncated or edited file raises
ParserFileError naming the file and what is wrong.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
from pathlib import Path
from typing import Any, Sequence

import flax.errors
import flax.serialization
import jax
import jax.numpy as jnp
import numpy as np

from escape_jax.errors import UserError
from escape_jax.language import memory as goal_memory
from escape_jax.language.labels import FIELDS, LabelSpace, constrained_decode
from escape_jax.language.parser import Parser, ParserConfig
from escape_jax.language.tokenizer import Tokenizer

PARSER_DIR = Path(__file__).resolve().parent.parent / "data" / "parser"
PARAMS_FILE, META_FILE = "params.msgpack", "meta.json"
FORMAT = 1


class ParserFileError(UserError):
    """The shipped or given parser files cannot be used."""


class _Predictor:
    """Text -> decoded fields, shared by a single parser and an ensemble (`predict_ids`)."""

    tokenizer: Tokenizer
    space: LabelSpace
    max_len: int

    def predict_ids(self, ids: np.ndarray) -> tuple[dict[str, np.ndarray], np.ndarray]:
        raise NotImplementedError

    def remembered(self, goals: Sequence[str]) -> np.ndarray:
        """How many training goals each goal's words equal, where a goal memory is used (B,)."""
        return np.zeros(len(goals), np.int64)

    def encode(self, goals: Sequence[str], steps: Sequence[Sequence[str] | None]) -> np.ndarray:
        """Token ids (B, L), L the longest padded length in the batch."""
        rows = [self.tokenizer.encode_episode(g, s, self.max_len)
                for g, s in zip(goals, steps)]
        out = np.zeros((len(rows), max(len(r) for r in rows)), np.int32)
        for i, r in enumerate(rows):
            out[i, :len(r)] = r
        return out

    def predict(self, goals: Sequence[str], steps: Sequence[Sequence[str] | None],
                batch_size: int = 256) -> tuple[list[dict[str, str]], np.ndarray]:
        """Field values (strings, as labels.field_values) and joint probabilities per text.

        Texts are grouped by padded length so each batch compiles once per length bucket."""
        if len(goals) != len(steps):
            raise ValueError(f"{len(goals)} goals but {len(steps)} step lists")
        ids_all = [self.tokenizer.encode_episode(g, s, self.max_len)
                   for g, s in zip(goals, steps)]
        values: list[dict[str, str] | None] = [None] * len(goals)
        probs = np.zeros(len(goals), np.float64)
        by_len: dict[int, list[int]] = {}
        for i, r in enumerate(ids_all):  # padding is masked: few buckets, few compiles
            by_len.setdefault(_bucket(int(np.count_nonzero(r)), self.max_len), []).append(i)
        for length, members in sorted(by_len.items()):
            rows = min(batch_size, max(8, 1 << (len(members) - 1).bit_length()))
            for k in range(0, len(members), rows):
                chunk = members[k:k + rows]
                ids = np.zeros((rows, length), np.int32)
                ids[:, 0] = 2  # unused rows: a lone <goal>
                for j, i in enumerate(chunk):
                    row = ids_all[i][:length]
                    ids[j, :len(row)] = row
                idx, score = self.predict_ids(ids)
                for j, i in enumerate(chunk):
                    values[i] = {f: self.space.values[f][int(idx[f][j])] for f in FIELDS}
                    probs[i] = float(np.exp(score[j]))
        return values, probs


@dataclasses.dataclass(frozen=True)
class ParserBundle(_Predictor):
    tokenizer: Tokenizer
    space: LabelSpace
    config: ParserConfig
    params: Any = dataclasses.field(repr=False)
    info: dict = dataclasses.field(default_factory=dict, compare=False)
    source: str = dataclasses.field(default="", compare=False)   # the folder it was read from

    @functools.cached_property
    def _predict(self):
        model, space = Parser(self.config), self.space

        @jax.jit
        def predict(params, ids):
            logits = model.apply({"params": params}, ids)
            logp = {f: jax.nn.log_softmax(logits[f]) for f in FIELDS}
            return constrained_decode(space, logp)
        return predict

    @property
    def max_len(self) -> int:
        return self.config.max_len

    @property
    def _logp(self):
        return _log_probs(self.config)

    def predict_ids(self, ids: np.ndarray) -> tuple[dict[str, np.ndarray], np.ndarray]:
        """Decoded label indices per field (B,) and joint log-probabilities (B,)."""
        idx, score = self.fitting(self._predict, ids)
        return {f: np.asarray(v) for f, v in idx.items()}, np.asarray(score)

    def fitting(self, fn, ids):
        """fn(params, ids); params that do not fit the config (a name or shape flax checks
        at the first trace) are a ParserFileError naming the folder."""
        try:
            return fn(self.params, jnp.asarray(ids))
        except flax.errors.FlaxError as e:
            raise ParserFileError(f"{self.source or 'parser'}: its params do not fit the "
                                  f"config in its {META_FILE} ({type(e).__name__}: {e})") from None

    def save(self, folder: str | Path, info: dict | None = None) -> Path:
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        blob = flax.serialization.to_bytes(jax.device_get(self.params))
        meta = {"format": FORMAT, "config": self.config.to_json(),
                "tokenizer": self.tokenizer.to_json(), "labels": self.space.to_json(),
                "params_sha256": hashlib.sha256(blob).hexdigest(), "info": info or self.info}
        (folder / PARAMS_FILE).write_bytes(blob)
        (folder / META_FILE).write_text(json.dumps(meta, indent=0))
        return folder


@dataclasses.dataclass(frozen=True)
class Ensemble(_Predictor):
    """Parsers sharing a tokenizer and label space whose log-probabilities are averaged before
    the constrained decoding (the goal-only mode: goal specialists + the two-mode parser), with
    the prior of a goal memory added where the goal was seen in training (goal-only ids only)."""

    members: tuple[ParserBundle, ...]
    memory: goal_memory.GoalMemory | None = None

    def __post_init__(self):
        if not self.members:
            raise ValueError("an ensemble needs at least one parser")
        for m in self.members[1:]:
            if m.tokenizer != self.members[0].tokenizer or m.space != self.members[0].space:
                raise ParserFileError("ensemble members differ in vocabulary or label space")
        if self.memory is not None and self.memory.fingerprint != goal_memory.fingerprint(
                self.tokenizer, self.space):
            raise ParserFileError("the goal memory indexes another vocabulary or label space")
        if self.memory is not None and self.memory.max_len != self.max_len:
            raise ParserFileError(f"the goal memory encoded goals at max_len "
                                  f"{self.memory.max_len}, the ensemble at {self.max_len}")

    @property
    def tokenizer(self) -> Tokenizer:
        return self.members[0].tokenizer

    @property
    def space(self) -> LabelSpace:
        return self.members[0].space

    @property
    def max_len(self) -> int:
        return min(m.config.max_len for m in self.members)

    @functools.cached_property
    def _decode(self):
        space = self.space
        return jax.jit(lambda logp: constrained_decode(space, logp))

    def remembered(self, goals: Sequence[str]) -> np.ndarray:
        if self.memory is None:
            return super().remembered(goals)
        return self.memory.matches(self.encode(goals, [None] * len(goals)))

    def predict_ids(self, ids: np.ndarray) -> tuple[dict[str, np.ndarray], np.ndarray]:
        dev = jnp.asarray(ids)
        mean = _mean_log_probs([m.fitting(m._logp, dev) for m in self.members])
        if self.memory is not None:
            prior = self.memory.prior(np.asarray(ids))
            mean = {f: np.asarray(mean[f]) + prior[f] for f in FIELDS}
        idx, score = self._decode(mean)
        return {f: np.asarray(v) for f, v in idx.items()}, np.asarray(score)


@jax.jit
def _mean_log_probs(logps: list[dict]) -> dict:
    """The members' mean log-probabilities per field, one traced function (as jax operations
    one at a time, each would be traced and looked up in the compile cache on its first call:
    0.2 s of a warm `escape parse`)."""
    return {f: sum(lp[f] for lp in logps) / len(logps) for f in FIELDS}


def _bucket(n: int, max_len: int) -> int:
    """Prediction lengths: 16 (a goal is 10.3 tokens on average), 32, 64, 128, ... capped at
    max_len; `n` is the text's real length (padding is masked, so the bucket changes the cost,
    not the result)."""
    b = 16
    while b < n:
        b *= 2
    return min(b, max_len)


@functools.lru_cache(maxsize=8)
def _log_probs(config: ParserConfig):
    """Jitted (params, ids) -> per-field log-probabilities, one per config: the members of an
    ensemble that share a config share its traces and compiles (7 parsers, 2 configs)."""
    model = Parser(config)
    return jax.jit(lambda params, ids: {f: jax.nn.log_softmax(v) for f, v in
                                        model.apply({"params": params}, ids).items()})


def load(folder: str | Path | None = None) -> ParserBundle:
    """The parser saved in `folder` (default: the one shipped with the package)."""
    folder = Path(folder) if folder is not None else PARSER_DIR
    meta_path, params_path = folder / META_FILE, folder / PARAMS_FILE
    for p in (meta_path, params_path):
        if not p.is_file():
            raise ParserFileError(f"parser file missing: {p} (train one with "
                                  f"escape_jax.language.train.train(out_dir=...))")
    try:
        meta = json.loads(meta_path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise ParserFileError(f"{meta_path}: not valid JSON ({e})") from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        raise ParserFileError(f"{meta_path}: not a format-{FORMAT} parser description")
    blob = params_path.read_bytes()
    if hashlib.sha256(blob).hexdigest() != meta.get("params_sha256"):
        raise ParserFileError(f"{params_path}: corrupt (sha256 differs from {meta_path.name})")
    try:
        config = ParserConfig.from_json(meta["config"])
        tokenizer = Tokenizer.from_json(meta["tokenizer"])
        space = LabelSpace.from_json(meta["labels"])
    except (KeyError, TypeError, ValueError) as e:
        raise ParserFileError(f"{meta_path}: {e}") from None
    try:
        params = flax.serialization.msgpack_restore(blob)
    except Exception as e:  # msgpack raises many kinds; all mean the same to the user
        raise ParserFileError(f"{params_path}: unreadable params ({type(e).__name__}: {e})") from None
    if not _is_param_tree(params):
        raise ParserFileError(f"{params_path}: unreadable params (not a tree of arrays)")
    # No template of the params' shapes: flax checks every param's name and shape against
    # the config at the first prediction (`_fitting`), and tracing one costs 0.2 s a config.
    return ParserBundle(tokenizer, space, config, jax.device_put(params), meta.get("info", {}),
                        source=str(folder))


def _is_param_tree(tree) -> bool:
    if isinstance(tree, dict):
        return bool(tree) and all(isinstance(k, str) and _is_param_tree(v) for k, v in tree.items())
    return isinstance(tree, np.ndarray)


def folder_for(mode: str, folder: str | Path | None = None) -> list[Path]:
    """The parser folders serving an input mode, ensembled when there are several: for
    "goal+steps", `<folder>` and its `member_*` subfolders; for "goal", the goal-only
    specialists `<folder>/goal` and `<folder>/goal_*`, then `<folder>` (the two-mode parser).
    (Members trained with steps made the goal-only ensemble worse: 0.794 against 0.801.)"""
    if mode not in ("goal", "goal+steps"):
        raise ValueError(f"unknown input mode {mode!r}; known: ('goal', 'goal+steps')")
    base = Path(folder) if folder is not None else PARSER_DIR
    sub = lambda pattern: sorted(p for p in base.glob(pattern) if (p / META_FILE).is_file())
    if mode == "goal":
        return sub("goal") + sub("goal_*") + [base]
    return [base] + sub("member_*")


@functools.lru_cache(maxsize=8)
def _load_cached(folder: str) -> ParserBundle:
    return load(folder)


@functools.lru_cache(maxsize=8)
def _shipped(folders: tuple[str, ...], memory_folder: str | None):
    members = tuple(_load_cached(f) for f in folders)
    try:
        memory = (goal_memory.load(memory_folder, members[0].tokenizer, members[0].space)
                  if memory_folder is not None else None)
    except goal_memory.MemoryFileError as e:
        raise ParserFileError(str(e)) from None
    return members[0] if len(members) == 1 and memory is None else Ensemble(members, memory)


def shipped(mode: str = "goal+steps", folder: str | Path | None = None):
    """The parser (a ParserBundle or an Ensemble) for an input mode, by default the packaged
    one, loaded once per process; in the goal-only mode with `<folder>/goal_memory.npz` when
    the folder has one."""
    folders = folder_for(mode, folder)
    memory_folder = str(folders[-1]) if mode == "goal" else None
    return _shipped(tuple(str(f) for f in folders), memory_folder)

"""Word tokenizer built from ALFRED's annotations, robust to case, punctuation and typos.

Turkers' text is full of misspellings ("lampp", "credt", "tomatoe"), glued words ("alarmclock")
and digits ("2 pencils"). Instead of a learned subword model (nothing pretrained can be
downloaded), every word outside the vocabulary is mapped, deterministically, to
  1. the number word of a digit string ("2" -> "two"),
  2. two vocabulary words it is glued from ("butterknife" -> "butter knife"),
  3. the closest vocabulary word within a small edit distance (frequency breaks ties),
  4. or the unknown token.
The training text goes through the same mapping, so the model only ever sees vocabulary words.
"""

from __future__ import annotations

import collections
import dataclasses
import functools
import re
from typing import Iterable, Sequence

import numpy as np

PAD, UNK, GOAL, STEP = "<pad>", "<unk>", "<goal>", "<step>"
SPECIALS = (PAD, UNK, GOAL, STEP)
PAD_ID, UNK_ID, GOAL_ID, STEP_ID = range(4)

_WORD = re.compile(r"[a-z]+|[0-9]+")
_NUMBERS = {"0": "zero", "1": "one", "2": "two", "3": "three", "4": "four", "5": "five",
            "6": "six", "7": "seven", "8": "eight", "9": "nine", "10": "ten"}


def words(text: str) -> list[str]:
    """Lower-cased alphabetic / numeric runs: punctuation and case carry no meaning here."""
    return _WORD.findall(text.lower())


def edit_distance(a: str, b: str, limit: int) -> int:
    """Levenshtein distance with adjacent transpositions, or limit + 1 once it exceeds limit."""
    if abs(len(a) - len(b)) > limit:
        return limit + 1
    prev2, prev = None, list(range(len(b) + 1))
    for i, ca in enumerate(a, 1):
        cur = [i] + [0] * len(b)
        for j, cb in enumerate(b, 1):
            cur[j] = min(prev[j] + 1, cur[j - 1] + 1, prev[j - 1] + (ca != cb))
            if i > 1 and j > 1 and ca == b[j - 2] and a[i - 2] == cb:
                cur[j] = min(cur[j], prev2[j - 2] + 1)
        if min(cur) > limit:
            return limit + 1
        prev2, prev = prev, cur
    return prev[-1]


@dataclasses.dataclass(frozen=True)
class Tokenizer:
    """A fixed vocabulary (specials first, then words by falling frequency) and its counts."""

    vocab: tuple[str, ...]
    counts: tuple[int, ...]

    def __post_init__(self):
        if tuple(self.vocab[:len(SPECIALS)]) != SPECIALS:
            raise ValueError(f"tokenizer vocab must start with {SPECIALS}")
        if len(self.vocab) != len(self.counts):
            raise ValueError("tokenizer vocab and counts differ in length")

    @functools.cached_property
    def index(self) -> dict[str, int]:
        return {w: i for i, w in enumerate(self.vocab)}

    @functools.cached_property
    def _by_length(self) -> dict[int, list[str]]:
        out = collections.defaultdict(list)
        for w in self.vocab[len(SPECIALS):]:
            out[len(w)].append(w)
        return out

    @property
    def size(self) -> int:
        return len(self.vocab)

    @functools.cached_property
    def _memo(self) -> dict[str, tuple[str, ...]]:
        return {}

    def normalize_word(self, w: str) -> tuple[str, ...]:
        """The vocabulary words (or UNK) an input word stands for (memoised per tokenizer)."""
        out = self._memo.get(w)
        if out is None:
            out = self._memo[w] = _normalize(self, w)
        return out

    def tokens(self, text: str) -> list[str]:
        out = []
        for w in words(text):
            out.extend(self.normalize_word(w))
        return out

    def encode(self, text: str) -> list[int]:
        return [self.index.get(t, UNK_ID) for t in self.tokens(text)]

    def encode_episode(self, goal: str, steps: Sequence[str] | None, max_len: int) -> np.ndarray:
        """<goal> goal words [<step> step words]... padded to a multiple of 32, cut at max_len.

        Overlong texts lose words from the middle steps first: the goal, the first step and the
        last step (which names where the object ends up) are kept whole where possible.
        """
        parts = [[GOAL_ID] + self.encode(goal)]
        for s in steps or ():
            parts.append([STEP_ID] + self.encode(s))
        ids = _fit(parts, max_len)
        n = min(max_len, -(-max(len(ids), 1) // 32) * 32)
        out = np.zeros(n, np.int32)
        out[:len(ids)] = ids
        return out

    def to_json(self) -> dict:
        return {"vocab": list(self.vocab), "counts": list(self.counts)}

    @classmethod
    def from_json(cls, obj: dict) -> "Tokenizer":
        try:
            return cls(tuple(obj["vocab"]), tuple(int(c) for c in obj["counts"]))
        except (KeyError, TypeError) as e:
            raise ValueError(f"not a tokenizer description ({e})") from None


def _fit(parts: list[list[int]], max_len: int) -> list[int]:
    total = sum(map(len, parts))
    if total <= max_len:
        return [i for p in parts for i in p]
    # Trim the longest middle part one word at a time until it fits (deterministic).
    parts = [list(p) for p in parts]
    protected = {0, len(parts) - 1}
    while total > max_len:
        cand = [i for i in range(len(parts)) if i not in protected and len(parts[i]) > 1]
        if not cand:
            cand = [i for i in range(len(parts)) if len(parts[i]) > 1]
        if not cand:
            break
        i = max(cand, key=lambda k: (len(parts[k]), -k))
        parts[i].pop()
        total -= 1
    return [i for p in parts for i in p][:max_len]


def _normalize(tok: Tokenizer, w: str) -> tuple[str, ...]:
    index = tok.index
    if w in index:
        return (w,)
    if w in _NUMBERS:
        return (_NUMBERS[w],) if _NUMBERS[w] in index else (UNK,)
    if w.isdigit():
        return (UNK,)
    # Glued words: both halves frequent vocabulary words of three letters or more.
    best = None
    for k in range(3, len(w) - 2):
        a, b = w[:k], w[k:]
        if a in index and b in index:
            score = min(tok.counts[index[a]], tok.counts[index[b]])
            if score >= 5 and (best is None or score > best[0]):
                best = (score, (a, b))
    if best is not None:
        return best[1]
    if len(w) >= 3:
        limit = 1 if len(w) <= 5 else 2
        found = None
        for n in range(len(w) - limit, len(w) + limit + 1):
            for v in tok._by_length.get(n, ()):
                d = edit_distance(w, v, limit)
                if d <= limit:
                    key = (d, -tok.counts[index[v]], v)
                    if found is None or key < found:
                        found = key
        if found is not None:
            return (found[2],)
    return (UNK,)


def build_tokenizer(texts: Iterable[str], min_count: int = 2) -> Tokenizer:
    """Vocabulary of the words seen at least `min_count` times (rarer ones are mostly typos and
    are then corrected towards the frequent words), most frequent first, ties alphabetical."""
    if min_count < 1:
        raise ValueError(f"min_count must be >= 1, got {min_count}")
    counts = collections.Counter()
    for t in texts:
        counts.update(words(t))
    for d, name in _NUMBERS.items():  # digits count towards their number word
        if d in counts:
            counts[name] += counts.pop(d)
    kept = sorted((w for w, c in counts.items() if c >= min_count and not w.isdigit()),
                  key=lambda w: (-counts[w], w))
    if not kept:
        raise ValueError("no word occurs often enough to build a vocabulary")
    return Tokenizer(SPECIALS + tuple(kept), (0,) * len(SPECIALS) + tuple(counts[w] for w in kept))

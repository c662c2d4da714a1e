"""Tokenizer: case, punctuation, typos, glued words, digits and unknown words."""

import numpy as np
import pytest

from escape_jax.language.tokenizer import (GOAL_ID, PAD_ID, STEP_ID, UNK, Tokenizer,
                                           build_tokenizer, edit_distance, words)

TEXTS = ["Put the apple in the fridge.", "Pick up the alarm clock, turn on the lamp.",
         "Put two pencils on the desk", "Place the butter knife in the sink",
         "put a credit card on the table"] * 5


@pytest.fixture(scope="module")
def tok():
    return build_tokenizer(TEXTS, min_count=2)


def test_case_and_punctuation_do_not_matter(tok):
    assert tok.encode("PUT the Apple, in the FRIDGE!!!") == tok.encode("put the apple in the fridge")


def test_typos_are_corrected_to_vocabulary_words(tok):
    assert tok.tokens("put the appel in the fridg") == tok.tokens("put the apple in the fridge")
    assert tok.tokens("lampp") == ["lamp"]
    assert tok.tokens("credt") == ["credit"]


def test_glued_words_and_digits(tok):
    assert tok.tokens("alarmclock") == ["alarm", "clock"]
    assert tok.tokens("put 2 pencils") == ["put", "two", "pencils"]


def test_unknown_words_become_unk(tok):
    assert tok.tokens("xylophone zebra") == [UNK, UNK]
    assert tok.tokens("") == []


def test_episode_encoding_marks_steps_and_pads(tok):
    ids = tok.encode_episode("put the apple in the fridge", ["pick up the apple", "open the fridge"],
                             max_len=64)
    assert len(ids) == 32 and ids[0] == GOAL_ID and (ids == STEP_ID).sum() == 2
    assert ids[-1] == PAD_ID


def test_overlong_text_keeps_goal_and_last_step(tok):
    steps = ["pick up the apple"] + ["turn on the lamp"] * 20 + ["put the apple in the fridge"]
    ids = tok.encode_episode("put the apple in the fridge", steps, max_len=64)
    assert len(ids) == 64
    goal = tok.encode("put the apple in the fridge")
    assert list(ids[1:1 + len(goal)]) == goal
    last = np.flatnonzero(ids == STEP_ID)[-1]
    assert list(ids[last + 1:last + 1 + len(goal)]) == goal


def test_edit_distance():
    assert edit_distance("apple", "appel", 2) == 1  # transposition
    assert edit_distance("kitten", "sitting", 3) == 3
    assert edit_distance("a", "abcdef", 2) == 3  # over the limit


def test_bad_input_errors(tok):
    with pytest.raises(ValueError, match="min_count"):
        build_tokenizer(TEXTS, min_count=0)
    with pytest.raises(ValueError, match="no word"):
        build_tokenizer(["a b c"], min_count=5)
    with pytest.raises(ValueError, match="must start with"):
        Tokenizer(("apple",), (1,))
    assert Tokenizer.from_json(tok.to_json()) == tok
    assert words("It's 2 o'clock") == ["it", "s", "2", "o", "clock"]

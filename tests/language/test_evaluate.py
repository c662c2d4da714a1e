"""Evaluation report: fields, modes and JSON lines."""

import json

import pytest

from escape_jax.language.evaluate import evaluate, json_lines
from escape_jax.language.labels import FIELDS


def test_evaluate_small_split_both_modes():
    """The shipped parsers on valid_seen's first 10 trajectories (33 episodes): 31 right in
    each mode (measured 2026-12-18); a retrained or broken parser moves the figure."""
    for goal_only, mode in ((True, "goal"), (False, "goal+steps")):
        r = evaluate("valid_seen", goal_only=goal_only, limit=10)
        assert r["mode"] == mode and r["episodes"] == 33
        assert set(r["field_accuracy"]) == set(FIELDS)
        assert r["exact_match"] == r["exact_match_no_toggle"] == pytest.approx(31 / 33)
        assert min(r["field_accuracy"].values()) >= r["exact_match"]
        lines = [json.loads(x) for x in json_lines(r)]
        head = lines[0]
        assert head == {"name": "parser_exact_match", "split": "valid_seen", "mode": mode,
                        "value": r["exact_match"], "unit": "fraction"}
        assert all({"name", "value", "unit"} <= set(x) for x in lines)

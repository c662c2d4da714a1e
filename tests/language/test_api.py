"""The shipped parser: loads, parses real valid_seen instructions, explains bad input."""

import json

import pytest

from escape_jax.alfred.data import episodes, load_trajectories
from escape_jax.language import api
from escape_jax.language.api import cli_parse, parse, parse_many
from escape_jax.language.templates import Subgoal


def test_parses_handwritten_goals():
    p = parse("Put a washed apple in the fridge.")
    assert (p.task_type, p.object_target, p.parent_target) == (
        "pick_clean_then_place_in_recep", "Apple", "Fridge")
    assert p.mode == "goal" and 0 < p.confidence <= 1
    assert p.subgoals[0] == Subgoal("PickupObject", "Apple")
    assert Subgoal("ToggleObjectOn", "Faucet") in p.subgoals
    p = parse("PUT A HOT SLICE OF BREAD ON THE COUNTER!!")
    assert (p.task_type, p.object_target, p.object_sliced) == (
        "pick_heat_then_place_in_recep", "Bread", True)


def test_real_valid_seen_instructions():
    eps = episodes(load_trajectories("valid_seen", limit=12))
    parses = parse_many([e.goal for e in eps], [e.steps for e in eps])
    right = [p.task_type == e.task_type and p.pddl_params == e.pddl_params
             for p, e in zip(parses, eps)]
    assert sum(right) >= 0.8 * len(eps), [(e.goal, p.to_json()) for p, e in zip(parses, eps)]
    assert all(p.mode == "goal+steps" for p in parses)


def test_steps_as_newline_text():
    a = parse("put the mug in the coffee maker", "pick up the mug\nput the mug in the coffee maker")
    assert a.mode == "goal+steps" and a.parent_target == "CoffeeMachine"


@pytest.mark.parametrize("text,msg", [("", "empty instruction"), ("   ", "empty instruction"),
                                      ("qwxz vbnmq zzkj", "none of its words")])
def test_bad_input_raises_clear_errors(text, msg):
    with pytest.raises(ValueError, match=msg):
        parse(text)


def test_cli(capsys):
    assert cli_parse("Put two pencils in the drawer.", as_json=True) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["task_type"] == "pick_two_obj_and_place" and out["object_target"] == "Pencil"
    assert out["subgoals"][0] == {"action": "PickupObject", "target": "Pencil"}
    assert cli_parse("Look at the book under the lamp") == 0
    assert "subgoals" in capsys.readouterr().out
    assert cli_parse("") == 2
    assert "empty instruction" in capsys.readouterr().err
    assert cli_parse("put it", parser_dir="/nonexistent") == 2
    assert "missing" in capsys.readouterr().err
    assert api.LOW_CONFIDENCE < 1


def test_a_parse_below_the_floor_is_not_understood(capsys):
    assert cli_parse("asdkjh qwe zzzz") == 1
    out = capsys.readouterr()
    assert out.out == "" and "did not understand 'asdkjh qwe zzzz'" in out.err
    assert cli_parse("asdkjh qwe zzzz", as_json=True) == 1
    assert json.loads(capsys.readouterr().out)["understood"] is False
    p = parse("Put a washed apple in the fridge.")
    assert p.understood and p.to_json()["understood"] is True
    assert not api.Parse(*[""] * 5, False, api.UNDERSTOOD / 2, (), "goal").understood


def test_remembered_counts_training_goals_with_the_same_words():
    goal = episodes(load_trajectories("train", limit=1))[0].goal
    p, q, r = parse_many([goal.upper(), goal, "Put the mug from the microwave into the sink."],
                         [None, ["pick it up", "put it down"], None])
    assert p.remembered >= 1 and p.to_json()["remembered"] == p.remembered
    assert q.mode == "goal+steps" and q.remembered == 0  # the memory serves goal-only input
    assert r.remembered == 0
    assert "remembered" in api.format_parse(p) and "remembered" not in api.format_parse(r)

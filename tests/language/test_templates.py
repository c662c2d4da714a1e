"""Subgoal templates per task type, checked against ALFRED's expert plans."""

import pytest

from escape_jax.alfred.data import load_trajectories
from escape_jax.language.templates import (Subgoal, agreement, expand, expand_params,
                                           expert_interactions, knife_drop, normalise,
                                           object_type)


def seq(s):
    return tuple(Subgoal(*x.split(":")) for x in s.split())


def test_look():
    assert expand("look_at_obj_in_light", "Book", toggle_target="FloorLamp") == seq(
        "PickupObject:Book ToggleObjectOn:FloorLamp")


def test_pick_and_place_opens_openable_parents():
    assert expand("pick_and_place_simple", "Mug", "Cabinet") == seq(
        "PickupObject:Mug OpenObject:Cabinet PutObject:Cabinet CloseObject:Cabinet")
    assert expand("pick_and_place_simple", "Mug", "Desk") == seq("PickupObject:Mug PutObject:Desk")


def test_place_two():
    assert expand("pick_two_obj_and_place", "Pencil", "Drawer") == seq(
        "PickupObject:Pencil OpenObject:Drawer PutObject:Drawer CloseObject:Drawer "
        "PickupObject:Pencil OpenObject:Drawer PutObject:Drawer CloseObject:Drawer")


def test_stack_never_opens_a_box():
    assert expand("pick_and_place_with_movable_recep", "Pen", "Dresser", "Box") == seq(
        "PickupObject:Pen PutObject:Box PickupObject:Box PutObject:Dresser")


def test_heat_cool_clean():
    assert expand("pick_heat_then_place_in_recep", "Egg", "CounterTop") == seq(
        "PickupObject:Egg OpenObject:Microwave PutObject:Microwave CloseObject:Microwave "
        "ToggleObjectOn:Microwave ToggleObjectOff:Microwave OpenObject:Microwave "
        "PickupObject:Egg CloseObject:Microwave PutObject:CounterTop")
    assert expand("pick_cool_then_place_in_recep", "Pan", "StoveBurner") == seq(
        "PickupObject:Pan OpenObject:Fridge PutObject:Fridge CloseObject:Fridge "
        "OpenObject:Fridge PickupObject:Pan CloseObject:Fridge PutObject:StoveBurner")
    assert expand("pick_clean_then_place_in_recep", "Cloth", "Toilet") == seq(
        "PickupObject:Cloth PutObject:SinkBasin ToggleObjectOn:Faucet ToggleObjectOff:Faucet "
        "PickupObject:Cloth PutObject:Toilet")


def test_sliced_target_uses_a_knife_then_the_slice():
    got = expand("pick_cool_then_place_in_recep", "Apple", "DiningTable", object_sliced=True)
    assert got[:4] == seq("PickupObject:Knife SliceObject:Apple PutObject:DiningTable "
                          "PickupObject:AppleSliced")
    assert got[-1] == Subgoal("PutObject", "DiningTable")
    assert knife_drop("Fridge") == "CounterTop"  # a fridge does not take knives


def test_bad_parameters_raise():
    with pytest.raises(ValueError, match="unknown task type"):
        expand("juggle", "Apple", "Desk")
    with pytest.raises(ValueError, match="needs a parent_target"):
        expand("pick_and_place_simple", "Apple")
    with pytest.raises(ValueError, match="needs a toggle_target"):
        expand("look_at_obj_in_light", "Book")
    with pytest.raises(ValueError, match="cannot be sliced"):
        expand("pick_and_place_simple", "Book", "Desk", object_sliced=True)
    with pytest.raises(ValueError, match="unknown subgoal action"):
        Subgoal("Juggle", "Apple")


def test_object_ids():
    assert object_type("Sink|-01.99|+01.14|-00.98|SinkBasin") == "SinkBasin"
    assert object_type("Apple|-01.5|+0.9|+01.0|AppleSliced_3") == "AppleSliced"
    assert object_type("Mug|+00.1|+00.9|-01.2") == "Mug"


def test_templates_match_expert_plans_of_valid_seen():
    trajs = load_trajectories("valid_seen")
    rates = agreement(trajs)
    assert set(rates) - {"all"} == {t["task_type"] for t in trajs}
    assert rates["all"]["normalised"] > 0.9, rates
    for tt, r in rates.items():
        assert r["normalised"] > 0.7, (tt, r)
        assert r["normalised"] >= r["strict"]
    # A plain expert plan equals its template exactly.
    t = next(t for t in trajs if t["task_type"] == "pick_heat_then_place_in_recep"
             and not t["pddl_params"]["object_sliced"]
             and expert_interactions(t) == expand_params(t["task_type"], t["pddl_params"]))
    assert len(expert_interactions(t)) >= 10


def test_normalise_removes_source_containers_and_knife_drop():
    expert = seq("OpenObject:Cabinet PickupObject:Mug CloseObject:Cabinet PutObject:Desk")
    assert normalise(expert) == normalise(seq("PickupObject:Mug PutObject:Desk"))
    a = seq("PickupObject:ButterKnife SliceObject:Apple PutObject:Microwave PickupObject:AppleSliced")
    b = seq("PickupObject:Knife SliceObject:Apple OpenObject:Cabinet PutObject:Cabinet "
            "CloseObject:Cabinet PickupObject:AppleSliced")
    assert normalise(a) == normalise(b)

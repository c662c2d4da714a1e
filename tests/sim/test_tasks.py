import jax.numpy as jnp
import pytest

from escape_jax import categories as cat
from escape_jax.sim.tasks import goal_conditions, name_match_table, task_from_pddl
from tests.sim.helpers import kitchen_state


def gc(state, task_type, visible=None, **pddl):
    task = task_from_pddl(task_type, pddl)
    vis = jnp.zeros_like(state.obj_active) if visible is None else visible
    s, ts = goal_conditions(state, task, vis)
    return int(s), int(ts)


def put(state, child, parent):
    return state.replace(obj_parent=state.obj_parent.at[child].set(parent))


def test_substring_matching_reproduces_alfred():
    m = name_match_table()
    t = cat.TYPE_ID
    assert m[t["Pot"], t["Potato"]] and m[t["Knife"], t["ButterKnife"]]
    assert m[t["Apple"], t["AppleSliced"]] and not m[t["AppleSliced"], t["Apple"]]
    assert m[t["Sink"], t["SinkBasin"]] and not m[t["Mug"], t["Cup"]]
    assert not m[-1].any()


def test_pick_and_place_simple():
    st, _, o = kitchen_state()
    assert gc(st, "pick_and_place_simple", object_target="Apple", parent_target="Fridge") == (0, 1)
    st = put(st, o["apple"], o["fridge"])
    assert gc(st, "pick_and_place_simple", object_target="Apple", parent_target="Fridge") == (1, 1)


def test_sliced_condition_adds_one():
    st, info, o = kitchen_state()
    pd = dict(object_target="Apple", parent_target="Fridge", object_sliced=True)
    assert gc(st, "pick_and_place_simple", **pd) == (0, 2)
    slices = [i for i, t in enumerate(info.types) if t == "AppleSliced"]
    st = st.replace(obj_active=st.obj_active.at[jnp.array(slices)].set(True)
                    .at[o["apple"]].set(False))
    assert gc(st, "pick_and_place_simple", **pd) == (1, 2)
    st = put(st, slices[0], o["fridge"])
    assert gc(st, "pick_and_place_simple", **pd) == (2, 2)


def test_pick_two_needs_the_same_receptacle():
    st, info, o = kitchen_state()
    slices = [i for i, t in enumerate(info.types) if t == "AppleSliced"]
    st = st.replace(obj_active=st.obj_active.at[jnp.array(slices)].set(True))
    pd = dict(object_target="AppleSliced".replace("Sliced", ""), parent_target="Fridge")
    # "Apple" matches the whole apple and its slices (objectId substring)
    st = put(st, slices[0], o["fridge"])
    assert gc(st, "pick_two_obj_and_place", **pd) == (1, 2)
    st = put(st, slices[1], o["microwave"])
    assert gc(st, "pick_two_obj_and_place", **pd) == (1, 2)
    st = put(st, slices[1], o["fridge"])
    assert gc(st, "pick_two_obj_and_place", **pd) == (2, 2)
    st = put(st, slices[2], o["fridge"])
    assert gc(st, "pick_two_obj_and_place", **pd) == (2, 2)   # capped at 2


def test_look_at_object_in_light():
    st, _, o = kitchen_state()
    pd = dict(object_target="Apple", toggle_target="DeskLamp")
    assert gc(st, "look_at_obj_in_light", **pd) == (0, 2)
    st = st.replace(held=jnp.int32(o["apple"]))
    assert gc(st, "look_at_obj_in_light", **pd) == (1, 2)
    st = st.replace(obj_on=st.obj_on.at[o["lamp"]].set(True))
    assert gc(st, "look_at_obj_in_light", **pd) == (1, 2)       # on but not visible
    vis = jnp.zeros_like(st.obj_active).at[o["lamp"]].set(True)
    assert gc(st, "look_at_obj_in_light", vis, **pd) == (2, 2)


@pytest.mark.parametrize("task,field", [("pick_clean_then_place_in_recep", "cleaned"),
                                        ("pick_heat_then_place_in_recep", "heated"),
                                        ("pick_cool_then_place_in_recep", "cooled")])
def test_state_change_tasks(task, field):
    st, _, o = kitchen_state()
    pd = dict(object_target="Mug", parent_target="Fridge")
    assert gc(st, task, **pd) == (0, 3)
    st = st.replace(**{field: getattr(st, field).at[o["mug"]].set(True)})
    assert gc(st, task, **pd) == (1, 3)
    st = put(st, o["apple"], o["fridge"])
    assert gc(st, task, **pd) == (1, 3)                          # the wrong object placed
    st = put(st, o["mug"], o["fridge"])
    assert gc(st, task, **pd) == (3, 3)


def test_movable_receptacle_task():
    st, _, o = kitchen_state()
    pd = dict(object_target="Knife", mrecep_target="Mug", parent_target="Fridge")
    assert gc(st, "pick_and_place_with_movable_recep", **pd) == (0, 3)
    st = put(st, o["knife"], o["mug"])
    assert gc(st, "pick_and_place_with_movable_recep", **pd) == (1, 3)
    st = put(st, o["mug"], o["fridge"])
    assert gc(st, "pick_and_place_with_movable_recep", **pd) == (3, 3)


def test_bad_task_parameters():
    with pytest.raises(ValueError, match="unknown task type"):
        task_from_pddl("make_coffee", {"object_target": "Mug"})
    with pytest.raises(ValueError, match="not an object type"):
        task_from_pddl("pick_and_place_simple", {"object_target": "Unicorn"})
    with pytest.raises(ValueError, match="empty"):
        task_from_pddl("pick_and_place_simple", {"object_target": ""})

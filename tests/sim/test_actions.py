import jax
import jax.numpy as jnp
import pytest

from escape_jax.sim import actions as A
from escape_jax.sim.state import drawn_objects
from tests.sim.helpers import CFG, kitchen_state, view_of

step = jax.jit(A.apply_action, static_argnums=4)


def do(state, action, obj=None):
    inst = view_of(-1 if obj is None else obj)
    mask = inst >= 0 if obj is not None else jnp.zeros_like(inst, bool)
    new, ok, err = step(state, A.ACTION_ID[action], mask, inst, CFG)
    return new, bool(ok), A.ERRORS[int(err)]


def test_the_action_table_keeps_alfreds_names_order_and_ids():
    """Datasets store actions and errors by id: the table's order is part of the format."""
    assert A.ACTIONS == ("MoveAhead_25", "RotateLeft_90", "RotateRight_90", "LookUp_15",
                         "LookDown_15", "PickupObject", "PutObject", "OpenObject", "CloseObject",
                         "ToggleObjectOn", "ToggleObjectOff", "SliceObject", "Stop")
    assert [int(a) for a in A.Action] == list(range(13)) and A.ACTION_ID["Stop"] == 12
    assert sorted(A.INTERACTIVE) == list(range(A.Action.PICKUP, A.Action.STOP))
    assert A.API_ACTION["MoveAhead"] is A.Action.MOVE and A.Action.STOP not in A.API_ACTION.values()
    assert A.Error(0).message == "" and A.ERRORS[A.Error.UNKNOWN] == "unknown action"
    assert len(set(A.ERRORS)) == len(A.Error) == 23


def test_navigation_moves_and_blocks():
    st, _, _ = kitchen_state(xz=(1.0, 2.0), yaw=0)
    st, ok, _ = do(st, "MoveAhead_25")
    assert ok and jnp.allclose(st.agent_xz, jnp.array([1.0, 2.25]))
    st, ok, err = do(st, "MoveAhead_25")           # the grid ends at z = 2.25
    assert not ok and "MoveAhead blocked" in err and jnp.allclose(st.agent_xz[1], 2.25)
    st, ok, _ = do(st, "RotateRight_90")
    assert ok and int(st.yaw) == 90
    st, ok, _ = do(st, "MoveAhead_25")             # yaw 90 faces +x
    assert ok and jnp.allclose(st.agent_xz, jnp.array([1.25, 2.25]))
    st, _, _ = do(st, "RotateLeft_90")
    st, _, _ = do(st, "RotateLeft_90")
    assert int(st.yaw) == 270


def test_look_limits():
    st, _, _ = kitchen_state(horizon=30)
    for _ in range(2):
        st, ok, _ = do(st, "LookDown_15")
        assert ok
    st, ok, err = do(st, "LookDown_15")
    assert not ok and "60" in err and int(st.horizon) == 60
    for _ in range(6):
        st, ok, _ = do(st, "LookUp_15")
        assert ok
    st, ok, err = do(st, "LookUp_15")
    assert not ok and "-30" in err and int(st.horizon) == -30


def test_pickup_rules():
    st, _, o = kitchen_state()
    _, ok, err = do(st, "PickupObject")                      # empty mask
    assert not ok and "Bad interact mask" in err
    _, ok, err = do(st, "PickupObject", o["counter"])
    assert not ok and "cannot be picked up" in err
    _, ok, err = do(st, "PickupObject", o["lamp"])            # about 1.9 m away
    assert not ok and "1.5 m" in err
    st2, ok, _ = do(st, "PickupObject", o["apple"])
    assert ok and int(st2.held) == o["apple"] and int(st2.obj_parent[o["apple"]]) == -1
    assert not bool(drawn_objects(st2)[o["apple"]])
    _, ok, err = do(st2, "PickupObject", o["mug"])
    assert not ok and "already holds" in err
    _, ok, err = do(st2, "PickupObject", o["apple"])          # the held object is left out
    assert not ok and "Bad interact mask" in err


def test_put_rules_and_closed_receptacles():
    st, _, o = kitchen_state(xz=(0.25, 2.25))
    _, ok, err = do(st, "PutObject", o["counter"])
    assert not ok and "nothing in hand" in err
    st, ok, _ = do(st, "PickupObject", o["apple"])
    assert ok
    _, ok, err = do(st, "PutObject", o["fridge"])
    assert not ok and "closed" in err
    _, ok, err = do(st, "PutObject", o["knife"])
    assert not ok and "not a receptacle" in err
    st, ok, _ = do(st, "OpenObject", o["fridge"])
    assert ok and bool(st.obj_open[o["fridge"]])
    _, ok, err = do(st, "OpenObject", o["fridge"])
    assert not ok and "already open" in err
    st, ok, _ = do(st, "PutObject", o["fridge"])
    assert ok and int(st.held) == -1 and int(st.obj_parent[o["apple"]]) == o["fridge"]
    assert bool(drawn_objects(st)[o["apple"]])
    st, ok, _ = do(st, "CloseObject", o["fridge"])
    assert ok and bool(st.cooled[o["apple"]]) and not bool(drawn_objects(st)[o["apple"]])
    _, ok, err = do(st, "CloseObject", o["fridge"])
    assert not ok and "already closed" in err


def test_put_lands_on_the_shelf_nearest_the_agents_body():
    from escape_jax.sim.actions import AGENT_BODY_HEIGHT
    from escape_jax.sim.state import NO_SHELF

    def put_apple(shelves):
        st, _, o = kitchen_state(xz=(0.25, 2.25), horizon=30)
        f = o["fridge"]
        row = jnp.full((st.scene.shelf_y.shape[1],), NO_SHELF).at[:len(shelves)].set(jnp.asarray(shelves))
        st = st.replace(scene=st.scene.replace(shelf_y=st.scene.shelf_y.at[f].set(row)))
        st, _, _ = do(st, "PickupObject", o["apple"])
        st, _, _ = do(st, "OpenObject", f)
        inst = jnp.full((CFG.resolution, CFG.resolution), f, jnp.int32)   # the fridge fills the view
        st, ok, _ = step(st, A.ACTION_ID["PutObject"], inst == f, inst, CFG)
        assert bool(ok) and int(st.obj_parent[o["apple"]]) == f
        return float(st.obj_pos[o["apple"], 1]), float(st.scene.surf_lo[f, 1]), float(st.scene.floor_y)

    y, floor, fy = put_apple([])
    assert y == pytest.approx(floor)                          # no shelves: the fridge's floor
    body = fy + AGENT_BODY_HEIGHT
    y, floor, _ = put_apple([body - 0.3, body + 0.05, body + 0.5])
    assert y == pytest.approx(body + 0.05)                    # the shelf nearest the body
    y, floor, _ = put_apple([floor + 0.03])                   # no room under a shelf 3 cm up
    assert y == pytest.approx(floor + 0.03)


def test_receptacle_compatibility():
    st, _, o = kitchen_state(xz=(1.25, 2.25))
    st, ok, _ = do(st, "PickupObject", o["apple"])
    assert ok
    _, ok, err = do(st, "PutObject", o["mug"])          # a mug takes cutlery, not apples
    assert not ok and "does not accept" in err
    st, _, _ = kitchen_state(xz=(1.5, 2.25))
    st, _, _ = do(st, "PickupObject", o["knife"])
    st, ok, _ = do(st, "OpenObject", o["microwave"])
    st, ok, _ = do(st, "PutObject", o["microwave"])     # THOR's looser rule: knives go anywhere
    assert ok and int(st.obj_parent[o["knife"]]) == o["microwave"]


def test_heat_in_microwave():
    st, _, o = kitchen_state(xz=(1.25, 2.25))
    st, _, _ = do(st, "PickupObject", o["apple"])
    st, _, _ = do(st, "OpenObject", o["microwave"])
    st, ok, _ = do(st, "PutObject", o["microwave"])
    assert ok
    st, _, _ = do(st, "CloseObject", o["microwave"])
    assert not bool(st.heated[o["apple"]])
    st, ok, _ = do(st, "ToggleObjectOn", o["microwave"])
    assert ok and bool(st.heated[o["apple"]]) and not bool(st.heated[o["mug"]])
    _, ok, err = do(st, "ToggleObjectOn", o["microwave"])
    assert not ok and "already on" in err
    st, ok, _ = do(st, "ToggleObjectOff", o["microwave"])
    assert ok and not bool(st.obj_on[o["microwave"]])
    _, ok, err = do(st, "ToggleObjectOff", o["microwave"])
    assert not ok and "already off" in err


def test_clean_under_faucet():
    st, _, o = kitchen_state(xz=(2.0, 2.25))
    st = st.replace(obj_dirty=st.obj_dirty.at[o["mug"]].set(True))
    st, _, _ = do(st, "PickupObject", o["mug"])
    st, ok, _ = do(st, "PutObject", o["sink"])
    assert ok and int(st.obj_parent[o["mug"]]) == o["sink"]
    # in the basin (x 2.3..2.9, z 2.6..3.2) on its floor, the whole mug inside it
    x, y, z = (float(v) for v in st.obj_pos[o["mug"]])
    h = st.scene.obj_half[o["mug"]]
    assert 2.3 + float(h[0]) - 1e-4 <= x <= 2.9 - float(h[0]) + 1e-4
    assert 2.6 + float(h[2]) - 1e-4 <= z <= 3.2 - float(h[2]) + 1e-4
    assert y == pytest.approx(float(st.scene.surf_lo[o["sink"], 1]))
    _, ok, err = do(st, "ToggleObjectOn", o["sink"])
    assert not ok and "cannot be toggled" in err
    st, ok, _ = do(st, "ToggleObjectOn", o["faucet"])
    assert ok and bool(st.cleaned[o["mug"]]) and not bool(st.obj_dirty[o["mug"]])


def test_slice_needs_a_knife_and_makes_slices():
    st, info, o = kitchen_state()
    _, ok, err = do(st, "SliceObject", o["apple"])
    assert not ok and "Knife" in err
    _, ok, err = do(st, "SliceObject", o["mug"])
    assert not ok and "cannot be sliced" in err
    st, _, _ = do(st, "PickupObject", o["knife"])
    st, ok, _ = do(st, "SliceObject", o["apple"])
    assert ok
    slices = [i for i, t in enumerate(info.types) if t == "AppleSliced"]
    assert len(slices) == CFG.slices_per_object
    assert all(bool(st.obj_active[i]) for i in slices) and not bool(st.obj_active[o["apple"]])
    assert all(int(st.obj_parent[i]) == o["counter"] for i in slices)
    _, ok, err = do(st, "SliceObject", o["apple"])
    assert not ok   # the whole apple is gone


def test_lamp_toggle_within_reach():
    st, _, o = kitchen_state(xz=(0.0, 0.75), yaw=270)
    st, ok, _ = do(st, "ToggleObjectOn", o["lamp"])
    assert ok and bool(st.obj_on[o["lamp"]])


def test_movable_receptacle_carries_contents():
    st, _, o = kitchen_state(xz=(1.25, 2.25))
    st, _, _ = do(st, "PickupObject", o["knife"])
    st, ok, _ = do(st, "PutObject", o["mug"])
    assert ok and int(st.obj_parent[o["knife"]]) == o["mug"]
    before = st.obj_pos[o["knife"]] - st.obj_pos[o["mug"]]
    st, ok, _ = do(st, "PickupObject", o["mug"])
    assert ok and not bool(drawn_objects(st)[o["knife"]])    # travels hidden with the mug
    st, ok, _ = do(st, "OpenObject", o["microwave"])
    st, ok, _ = do(st, "PutObject", o["microwave"])
    assert ok
    after = st.obj_pos[o["knife"]] - st.obj_pos[o["mug"]]
    assert jnp.allclose(before, after, atol=1e-5)


def test_failures_end_the_episode_and_stop_is_free():
    st, _, _ = kitchen_state()
    for i in range(CFG.max_fails):
        st, ok, _ = do(st, "PickupObject")
        assert not ok and bool(st.done) == (i == CFG.max_fails - 1)
    _, ok, err = do(st, "MoveAhead_25")
    assert not ok and "over" in err
    st, _, _ = kitchen_state()
    st, ok, _ = do(st, "Stop")
    assert ok and bool(st.done) and int(st.t) == 0


def test_unknown_action_and_wrong_mask_shape():
    st, _, _ = kitchen_state()
    inst = view_of(-1)
    new, ok, err = step(st, 99, inst >= 0, inst, CFG)
    assert not bool(ok) and A.ERRORS[int(err)] == "unknown action" and int(new.fails) == 1
    with pytest.raises(ValueError, match="mask shape"):
        A.apply_action(st, 5, jnp.zeros((3, 3), bool), inst, CFG)


def test_vmap_matches_single_steps():
    st, _, o = kitchen_state()
    batch = jax.tree.map(lambda *x: jnp.stack(x), st, st)
    inst = jnp.stack([view_of(o["apple"]), view_of(o["counter"])])
    acts = jnp.array([A.ACTION_ID["PickupObject"]] * 2)
    out, ok, err = jax.vmap(A.apply_action, in_axes=(0, 0, 0, 0, None))(batch, acts, inst >= 0, inst, CFG)
    assert list(map(bool, ok)) == [True, False]
    single, _, _ = do(st, "PickupObject", o["apple"])
    assert int(out.held[0]) == int(single.held)

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from escape_jax.sim.env import Env
from tests.sim.helpers import CFG, kitchen_state


@pytest.fixture(scope="module")
def env():
    return Env(CFG)


def test_bad_poses_are_rejected(env):
    st, _, _ = kitchen_state()
    with pytest.raises(ValueError, match="multiple of 90"):
        env.reset(st.replace(yaw=jnp.int32(45)))
    with pytest.raises(ValueError, match="horizon 75"):
        env.reset(st.replace(horizon=jnp.int32(75)))
    with pytest.raises(ValueError, match="not a navigable cell"):
        env.reset(st.replace(agent_xz=jnp.array([9.0, 9.0])))


def test_bad_actions_raise_and_leave_the_state_intact(env):
    st, _, _ = kitchen_state()
    st, fr = env.reset(st)
    with pytest.raises(ValueError, match="unknown action 'Jump'"):
        env.step(st, fr, "Jump")
    with pytest.raises(ValueError, match="needs an interaction mask"):
        env.step(st, fr, "PickupObject")
    with pytest.raises(ValueError, match="mask has shape"):
        env.step(st, fr, "PickupObject", np.ones((5, 5), bool))
    with pytest.raises(ValueError, match="boolean"):
        env.step(st, fr, "PickupObject", np.ones(env.image_shape, np.uint8))
    assert int(st.t) == 0 and int(st.fails) == 0


def test_true_mask_interaction_from_the_rendered_frame(env):
    st, _, o = kitchen_state(xz=(0.75, 2.0), yaw=0, horizon=30)
    st, fr = env.reset(st)
    assert (np.asarray(fr.instance) == o["apple"]).any()
    st2, fr2, info = env.step(st, fr, "PickupObject", np.asarray(fr.instance) == o["apple"])
    assert info.success and info.error == "" and int(st2.held) == o["apple"]
    assert not (np.asarray(fr2.instance) == o["apple"]).any()       # it is in the hand now
    _, _, info = env.step(st2, fr2, "PickupObject", np.asarray(fr2.instance) == o["counter"])
    assert not info.success and "cannot be picked up" in info.error


def test_opening_the_fridge_shows_what_is_inside(env):
    st, _, o = kitchen_state(xz=(0.0, 1.75), yaw=0, horizon=15)
    st = st.replace(obj_parent=st.obj_parent.at[o["mug"]].set(o["fridge"]),
                    obj_pos=st.obj_pos.at[o["mug"]].set(jnp.array([0.0, 0.8, 2.9])))
    st, fr = env.reset(st)
    assert not (np.asarray(fr.instance) == o["mug"]).any()
    st, fr, info = env.step(st, fr, "OpenObject", np.asarray(fr.instance) == o["fridge"])
    assert info.success and (np.asarray(fr.instance) == o["mug"]).any()


def test_same_state_same_frame_and_batch_equals_single(env):
    st, _, o = kitchen_state(xz=(0.75, 2.0))
    _, a = env.reset(st)
    _, b = env.reset(st)
    for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b)):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))
    batch = jax.tree.map(lambda *x: jnp.stack(x), st, st)
    frames = env.render_batch(batch)
    np.testing.assert_array_equal(np.asarray(frames.rgb[1]), np.asarray(a.rgb))
    masks = jnp.stack([a.instance == o["apple"], a.instance == o["counter"]])
    new, new_frames, ok, err = env.step_batch(batch, frames, [5, 5], masks)
    assert list(map(bool, ok)) == [True, False]
    single, single_frame, _ = env.step(st, a, "PickupObject", np.asarray(a.instance == o["apple"]))
    np.testing.assert_array_equal(np.asarray(new_frames.rgb[0]), np.asarray(single_frame.rgb))

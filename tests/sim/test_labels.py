import jax.numpy as jnp
import numpy as np

from escape_jax import categories as cat
from escape_jax import geometry
from escape_jax.config import SimConfig
from escape_jax.sim import actions as A
from escape_jax.sim.env import Env
from escape_jax.sim.labels import monitor_label, update_map
from tests.sim.helpers import kitchen_state

CFG = SimConfig.tiny(resolution=64)
G = 40


def test_map_label_cells_are_where_the_objects_are():
    env = Env(CFG)
    st, info, o = kitchen_state(xz=(1.0, 1.5), yaw=0, horizon=30)
    st, fr = env.reset(st)
    origin = st.agent_xz
    m = np.asarray(update_map(jnp.zeros((G, G, cat.NUM_CLASSES), bool), fr.semantic,
                              fr.instance, fr.depth, st, origin, CFG))
    inst = np.asarray(fr.instance)
    seen = {int(i) for i in np.unique(inst) if i >= 0}
    for obj in seen:
        c = cat.class_of_type(info.types[obj])
        lo = np.asarray(st.obj_pos[obj] - st.scene.obj_half[obj])[[0, 2]]
        hi = np.asarray(st.obj_pos[obj] + st.scene.obj_half[obj])[[0, 2]]
        a = np.asarray(geometry.cell_index(lo, G, 0.25, origin))
        b = np.asarray(geometry.cell_index(hi, G, 0.25, origin))
        if c == cat.FLOOR_CLASS:
            continue
        box = m[max(a[0] - 1, 0):b[0] + 2, max(a[1] - 1, 0):b[1] + 2, c]
        assert box.any(), f"{info.types[obj]} missing from its cells"
    apple = cat.CLASS_ID["Apple"]
    cells = np.argwhere(m[..., apple])
    pos = np.asarray(geometry.cell_index(np.asarray(st.obj_pos[o["apple"]])[[0, 2]], G, 0.25, origin))
    assert len(cells) and np.abs(cells - pos).max() <= 1       # nowhere else
    # free floor is never marked under the counter
    assert not m[..., cat.FLOOR_CLASS][m[..., cat.CLASS_ID["CounterTop"]]].any()


def test_map_label_accumulates():
    env = Env(CFG)
    st, _, _ = kitchen_state(xz=(1.0, 1.5), yaw=0)
    st, fr = env.reset(st)
    m1 = update_map(jnp.zeros((G, G, cat.NUM_CLASSES), bool), fr.semantic, fr.instance, fr.depth,
                    st, st.agent_xz, CFG)
    st2, fr2, _ = env.step(st, fr, "RotateLeft_90")
    m2 = update_map(m1, fr2.semantic, fr2.instance, fr2.depth, st2, st.agent_xz, CFG)
    a, b = np.asarray(m1).copy(), np.asarray(m2).copy()
    a[..., cat.FLOOR_CLASS] = b[..., cat.FLOOR_CLASS] = False
    assert (b >= a).all() and b.sum() > a.sum()


def test_monitor_label():
    """Manipulable classes within range, whatever the subgoal: what the monitor must see while
    the agent walks (the old label was all False then)."""
    env = Env(CFG)
    st, _, o = kitchen_state(xz=(0.75, 2.0), yaw=0, horizon=30)
    st, fr = env.reset(st)
    lab = np.asarray(monitor_label(st, fr.instance, CFG))
    assert lab[cat.CLASS_ID["Apple"]] and lab[cat.CLASS_ID["Knife"]]
    assert lab[cat.CLASS_ID["CounterTop"]]            # a receptacle in range is manipulable
    assert not lab[cat.CLASS_ID["DeskLamp"]] and not lab[cat.CLASS_ID["Floor"]]
    far = st.replace(agent_xz=st.agent_xz - jnp.array([0.0, 2.0]))  # the same view, 2 m back
    st2, fr2 = env.reset(far)
    assert not np.asarray(monitor_label(st2, fr2.instance, CFG))[cat.CLASS_ID["Apple"]]

"""The film source: predicted 2D semantics and depth lifted exactly as the map label is."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from escape_jax import categories as cat
from escape_jax import mapping
from escape_jax.agent import perception as P
from escape_jax.errors import UserError
from escape_jax.model.config import MappingConfig
from escape_jax.model.depth import bin_centres
from escape_jax.sim.env import Env
from escape_jax.sim.labels import update_map_at
from escape_jax.train.config import MonitorTrainConfig
from escape_jax.train.monitor import compiled_monitor
from tests.sim.helpers import CFG, kitchen_state

MCFG = MappingConfig.tiny(depth_bins=8, class_embed=True)
MONCFG = MonitorTrainConfig.tiny()
FRIDGE = cat.CLASS_ID["Fridge"]
POSES = np.array([[0.0, 0.0, 0.0, 30.0], [0.5, -0.25, 90.0, 0.0]], np.float32)


@pytest.fixture(scope="module")
def params():
    return {"mapping": mapping.init_params(0, MCFG), "mcfg": MCFG,
            "monitor": compiled_monitor(MONCFG)[2](0).params, "moncfg": MONCFG}


def worlds():
    """The batched world states of the two frames POSES describe."""
    states = [kitchen_state()[0], kitchen_state((1.5, 2.0), yaw=90, horizon=0)[0]]
    return jax.tree.map(lambda *x: jnp.stack(x), *states)


@pytest.fixture(scope="module")
def frames():
    return Env(CFG).render_batch(worlds())


def source(params, mapping_params=None):
    p = params if mapping_params is None else {**params, "mapping": mapping_params}
    return P.Perception("film", CFG, MCFG.grid_size, MCFG.cell, p)


def forced(net, fridge: float, others: float, depth_bin: int = 1):
    """Params whose 2D features are one vector everywhere: FRIDGE's class logit is 4 * fridge,
    every other class's 4 * others, and the depth head puts all its mass on `depth_bin`."""
    net = jax.tree.map(lambda a: a, net)               # a copy to edit
    p = net["params"]
    d = MCFG.mask_dim
    p["pixel_head"]["conv2"] = {"kernel": jnp.zeros((1, 1, d, d)), "bias": jnp.ones(d)}
    table = others * jnp.ones((cat.NUM_CLASSES, d))
    p["grounder"]["class_embed"] = table.at[FRIDGE].set(fridge)
    p["depth_head"]["conv2"] = {"kernel": jnp.zeros((1, 1, MCFG.embed_dim, MCFG.depth_bins)),
                                "bias": 50.0 * jax.nn.one_hot(depth_bin, MCFG.depth_bins)}
    return net


def test_one_batched_step_gives_a_view_and_reads_rgb_and_pose_only(params, frames):
    src = source(params)
    state = src.init(2)
    classes = np.array([[FRIDGE, 0, -1], [3, -1, -1]], np.int32)
    state, view = src.step(state, frames, POSES, np.ones(2, bool), classes, None)
    g, s = MCFG.grid_size, CFG.resolution
    assert state.hits.shape == (2, g, g, cat.NUM_CLASSES) and state.looks.shape == (2, g, g)
    assert view.navigable.shape == view.obstacle.shape == view.top.shape == (2, g, g)
    assert view.class_map.shape == (2, 3, g, g) and view.masks.shape == (2, 3, s, s)
    assert view.manipulable.shape == (2, cat.NUM_CLASSES)
    assert not view.masks[0, 2].any() and not view.class_map[1, 1:].any()
    # the truth in the frame is never read: scrambling it changes nothing
    fake = frames.replace(semantic=jnp.zeros_like(frames.semantic),
                          instance=jnp.full_like(frames.instance, -1),
                          depth=jnp.ones_like(frames.depth))
    state2, view2 = src.step(src.init(2), fake, POSES, np.ones(2, bool), classes, None)
    assert all(np.array_equal(a, b) for a, b in zip(jax.tree.leaves(state),
                                                     jax.tree.leaves(state2)))
    assert all(np.array_equal(a, b) for a, b in zip(jax.tree.leaves(view),
                                                     jax.tree.leaves(view2)))


def test_the_lifted_map_is_the_labels_lifting_of_the_predictions(params, frames):
    """Everywhere FRIDGE at the centre of depth bin 1 (1.125 m): the map is `update_map_at`
    of exactly that; the masks are the class logits > 0; with every logit < 0 nothing is
    lifted, though the argmax still picks a class."""
    src = source(params, forced(params["mapping"], 1.0, -1.0))
    classes = np.array([[FRIDGE, 5, -1]] * 2, np.int32)
    state, view = src.step(src.init(2), frames, POSES, np.ones(2, bool), classes, None)
    state = np.asarray(P.film_map(state))
    for i in range(2):
        want = _label_lift(jnp.zeros_like(state[i]), POSES[i])
        assert want.any() and np.array_equal(state[i], want)
    assert view.masks[:, 0].all() and not view.masks[:, 1].any()
    assert np.array_equal(view.class_map[:, 0], state[..., FRIDGE].astype(np.float32))
    assert np.all(view.top[state[..., FRIDGE]] == FRIDGE)

    none = source(params, forced(params["mapping"], -1.0, -0.5))
    state, view = none.step(none.init(2), frames, POSES, np.ones(2, bool), classes, None)
    assert not state.hits.any() and not state.looks.any() and not view.masks.any()


def _label_lift(m, pose, cls=FRIDGE):
    """`update_map_at` of `cls` everywhere at the centre of depth bin 1 from `pose`."""
    s = CFG.resolution
    return update_map_at(m, jnp.full((s, s), cls), jnp.zeros((s, s), jnp.int32),
                         jnp.full((s, s), bin_centres(MCFG)[1]), pose[:2], pose[2], pose[3],
                         jnp.zeros(2), CFG, MCFG.cell)


def test_the_map_is_cumulative(params, frames):
    """With film_share 0 the map is the label's cumulative lifting of every frame."""
    src = source(params, forced(params["mapping"], 1.0, -1.0))
    classes = np.full((2, 3), -1, np.int32)
    first, _ = src.step(src.init(2), frames, POSES, np.ones(2, bool), classes, None)
    turned = POSES + np.array([0.25, 0.0, 90.0, 0.0], np.float32)
    second, _ = src.step(first, frames, turned, np.ones(2, bool), classes, None)
    assert np.all(second.hits >= first.hits)            # no cell cleared
    assert P.film_map(second).sum() > P.film_map(first).sum()   # and the new frame added some
    for i in range(2):
        want = _label_lift(_label_lift(jnp.zeros(second.hits.shape[1:], bool), POSES[i]),
                           turned[i])
        assert np.array_equal(P.film_map(second)[i], want)
    fresh = src.reset(second, 0)
    assert not fresh.hits[0].any() and not fresh.looks[0].any()
    assert np.array_equal(fresh.hits[1], second.hits[1])


def test_the_share_rule_keeps_a_class_only_where_it_holds_its_share_of_frames():
    m = P.film_fresh(2)
    a, b, floor = 3, 7, cat.FLOOR_CLASS
    hits = m.hits.at[0, 0, a].set(1).at[0, 0, b].set(3)    # a once, b thrice in 3 frames
    hits = hits.at[1, 1, floor].set(2).at[1, 1, a].set(1)  # Floor twice, a once in 3
    hits = hits.at[0, 1, floor].set(1)                     # Floor alone
    m = P.FilmMap(hits=hits, looks=m.looks.at[0, 0].set(3).at[1, 1].set(3).at[0, 1].set(1))
    anyf, third = np.asarray(P.film_map(m)), np.asarray(P.film_map(m, 0.34))
    assert anyf[0, 0, a] and anyf[0, 0, b] and anyf[1, 1, a] and not anyf[1, 1, floor]
    assert not third[0, 0, a] and third[0, 0, b]           # a misread once fades
    assert third[1, 1, floor] and not third[1, 1, a]        # and Floor is alone again
    assert anyf[0, 1, floor] and third[0, 1, floor] and anyf.sum() == 4 and third.sum() == 3


def test_the_source_reads_the_checkpoints_share(params, frames):
    """Fridge seen from one pose, then another class twice from it: under film_share 0.5 the
    Fridge holds a half of the cells' frames after two, a third after three, and fades."""
    p = {**params, "mcfg": dataclasses.replace(MCFG, film_share=0.5)}
    fridge = P.Perception("film", CFG, MCFG.grid_size, MCFG.cell,
                          {**p, "mapping": forced(params["mapping"], 1.0, -1.0)})
    other = P.Perception("film", CFG, MCFG.grid_size, MCFG.cell,
                         {**p, "mapping": forced(params["mapping"], -1.0, 1.0)})
    classes = np.array([[FRIDGE, -1, -1]] * 2, np.int32)
    ok = np.ones(2, bool)
    state, _ = fridge.step(fridge.init(2), frames, POSES, ok, classes, None)
    state, two = other.step(state, frames, POSES, ok, classes, None)
    state, three = other.step(state, frames, POSES, ok, classes, None)
    assert two.class_map[:, 0].any() and np.array_equal(
        two.class_map[:, 0] > 0, np.asarray(state.looks > 0))
    assert not three.class_map[:, 0].any() and three.obstacle.any()
    with pytest.raises(UserError, match="film_share"):
        dataclasses.replace(MCFG, film_share=1.5)


def _export(tmp_path, name, params, meta):
    from escape_jax.train.checkpoint import Checkpointer, export_params
    from escape_jax.train.perception import TrainState

    state = TrainState(step=jnp.int32(0), params=params, opt_state=jnp.zeros(()))
    ck = Checkpointer(tmp_path / f"{name}-run")
    ck.save(1, state, meta)
    ck.close()
    return export_params(tmp_path / f"{name}-run", tmp_path / name, state)


def test_load_needs_a_depth_head_and_class_vectors(params, tmp_path, capsys, monkeypatch):
    from escape_jax import cli

    plain = MappingConfig.tiny(class_embed=True)
    bare = _export(tmp_path, "nodepth", mapping.init_params(0, plain),
                   {"kind": "perception", "mapping": dataclasses.asdict(plain)})
    memory = str(bare)                                           # no depth head
    with pytest.raises(UserError, match="depth head") as e:
        P.load("film", CFG, memory)
    assert P.FILM_TRAINING in str(e.value) and "\n" not in str(e.value)
    monkeypatch.chdir(tmp_path)
    assert cli.main(["evaluate", "--perception", "film", "--perception-dir", memory]) == 2
    # one line, nothing written
    err = capsys.readouterr().err.strip()
    assert "escape train film" in err and len(err.splitlines()) == 1
    assert not (tmp_path / "runs").exists()
    import escape_jax.eval.run_perception as RP                  # no film_cpu shipped
    with monkeypatch.context() as m:
        m.setattr(RP, "SHIPPED", tmp_path / "none")
        with pytest.raises(UserError, match="no film checkpoint is shipped"):
            P.load("film", CFG)

    with pytest.raises(UserError, match="depth_bins=0"):
        P.load("film", CFG, bare)

    good = _export(tmp_path, "depth", params["mapping"],
                   {"kind": "perception", "mapping": dataclasses.asdict(MCFG)})
    mon = _export(tmp_path, "monitor", params["monitor"],
                  {"kind": "monitor", "train": dataclasses.asdict(MONCFG)})
    src = P.load("film", CFG, good, mon)
    assert (src.name, src.grid, src.lifts, src.is_oracle, src.gt_masks) == (
        "film", MCFG.grid_size, True, False, False)
    assert all(np.array_equal(a, b) for a, b in zip(jax.tree.leaves(src.params["mapping"]),
                                                     jax.tree.leaves(params["mapping"])))

    a = cli.build_parser().parse_args(["evaluate", "--perception", "film"])
    assert a.perception == "film"
    choices = next(x.choices for x in cli.build_parser()._subparsers._group_actions[0]
                   .choices["evaluate"]._actions if x.dest == "perception")
    assert tuple(choices) == P.SOURCES

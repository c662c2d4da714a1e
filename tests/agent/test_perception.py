"""Escape's mask switches: `masks="agree"` keeps the grounding pixels the frame's 2D classes
back; `masks="static"` (the paper's w/ SQ) reads the class vectors alone; `mask_cells` marks the cells a mask lies on by the predicted depth."""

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
from tests.agent.test_film import POSES, forced, frames, params, worlds  # noqa: F401
from tests.sim.helpers import CFG

MCFG = MappingConfig.tiny(depth_bins=8, class_embed=True)
A, B, C = (cat.CLASS_ID[t] for t in ("Apple", "Bowl", "Fridge"))


def test_agreement_is_where_the_class_vectors_rank_the_class_first():
    d = 4
    table = jnp.zeros((cat.NUM_CLASSES, d)).at[A, 0].set(1.0).at[B, 1].set(1.0)
    feat = jnp.zeros((8, 8, d)).at[:, :4, 0].set(2.0).at[:, 4:, 1].set(2.0)
    agree = np.asarray(P.class_agreement({"params": {"grounder": {"class_embed": table}}},
                                         feat, jnp.array([A, B, C]), 32))
    assert agree.shape == (3, 32, 32)
    assert agree[0, :, :14].all() and not agree[0, :, 18:].any()
    assert agree[1, :, 18:].all() and not agree[1, :, :14].any()
    assert not agree[2].any()


def test_agree_masks_are_grounding_masks_cut_to_the_frame_classes(params, frames):  # noqa: F811
    classes = jnp.array([[A, B, C]] * 2, jnp.int32)
    views = {}
    for rule in P.MASK_RULES:
        src = P.Perception("escape", CFG, MCFG.grid_size, MCFG.cell, params, masks=rule)
        _, views[rule] = src.step(src.init(2), frames, POSES, np.ones(2, bool), classes, None)
    grounding, agree = np.asarray(views["grounding"].masks), np.asarray(views["agree"].masks)
    assert not (agree & ~grounding).any()                       # a subset
    feat = jax.vmap(lambda rgb: mapping.mapping_step(
        params["mapping"], mapping.init_memory(params["mapping"], MCFG),
        mapping.Observation(rgb=rgb, pose=jnp.asarray(POSES[0])))[1].feat2d)(frames.rgb)
    want = np.stack([np.asarray(P.class_agreement(params["mapping"], f, classes[0],
                                                  CFG.resolution)) for f in feat])
    np.testing.assert_array_equal(agree, grounding & want)
    np.testing.assert_array_equal(views["agree"].class_map, views["grounding"].class_map)
    # static: the class vectors' own masks, as the film source's on the same 2D side
    static = np.asarray(views["static"].masks)
    np.testing.assert_array_equal(views["static"].class_map, views["grounding"].class_map)
    film = P.Perception("film", CFG, MCFG.grid_size, MCFG.cell, params)
    _, fview = film.step(film.init(2), frames, POSES, np.ones(2, bool), classes, None)
    np.testing.assert_array_equal(static, np.asarray(fview.masks))
    assert not np.array_equal(static, grounding)


def test_a_mask_rule_is_escape_s_alone_and_needs_class_vectors(params):  # noqa: F811
    with pytest.raises(ValueError, match="only escape's masks"):
        P.load("oracle", CFG, masks="agree")
    with pytest.raises(ValueError, match="known rules"):
        P.load("escape", CFG, masks="vote")
    plain = MappingConfig.tiny()
    src = P.Perception("escape", CFG, plain.grid_size, plain.cell,
                       {**params, "mapping": mapping.init_params(0, plain), "mcfg": plain},
                       masks="agree")
    with pytest.raises(UserError, match="class_embed=False"):
        src.step(src.init(1), None, POSES[:1], np.ones(1, bool), np.zeros((1, 3), int), None)
    src = dataclasses.replace(src, masks="grounding", mask_cells=True)
    with pytest.raises(UserError, match="depth_bins=0"):
        src.step(src.init(1), None, POSES[:1], np.ones(1, bool), np.zeros((1, 3), int), None)


def test_a_mask_lifted_by_depth_marks_the_cells_it_lies_on():
    g, cell, s = 40, 0.25, CFG.resolution
    mask = np.zeros((2, s, s), bool)
    mask[0, s // 2 - 4:s // 2 + 4, s // 2 - 4:s // 2 + 4] = True    # 64 pixels, ahead
    mask[1, 0, 0] = True                                            # one pixel: too small
    depth = jnp.full((s, s), 2.0)
    pose = jnp.array([0.0, 0.0, 0.0, 0.0])
    seen = np.asarray(P.lifted_masks(jnp.asarray(mask), depth, pose, CFG, g, cell, 20.0))
    assert seen.shape == (2, g, g) and seen[0].any() and not seen[1].any()
    ix, iz = np.nonzero(seen[0])
    dist = np.hypot(ix - g // 2, iz - g // 2) * cell
    assert np.all(np.abs(dist - 2.0) <= 2 * cell)                   # 2 m from the camera


def test_mask_cells_add_to_the_class_map_only(params, frames):  # noqa: F811
    classes = jnp.array([[A, B, C]] * 2, jnp.int32)
    near = {**params, "mapping": forced(params["mapping"], 1.0, -1.0, depth_bin=1)}  # 1.1 m
    views = {}
    for on in (False, True):
        src = P.Perception("gt-masks", CFG, MCFG.grid_size, MCFG.cell, near, mask_cells=on)
        _, views[on] = src.step(src.init(2), frames, POSES, np.ones(2, bool), classes, None)
    assert np.all(views[True].class_map >= views[False].class_map)
    assert (views[True].class_map[0, 2] > views[False].class_map[0, 2]).any()   # the fridge
    np.testing.assert_array_equal(views[True].masks, views[False].masks)
    np.testing.assert_array_equal(views[True].navigable, views[False].navigable)


def test_the_view_holds_each_source_s_depth(params, frames):  # noqa: F811
    classes = jnp.array([[A, B, C]] * 2, jnp.int32)
    oracle = P.Perception("oracle", CFG)
    _, view = oracle.step(oracle.init(2), frames, POSES, np.ones(2, bool), classes, worlds())
    np.testing.assert_array_equal(view.depth, np.asarray(frames.depth).astype(np.float16))
    near = {**params, "mapping": forced(params["mapping"], 1.0, -1.0, depth_bin=1)}
    src = P.Perception("escape", CFG, MCFG.grid_size, MCFG.cell, near)
    _, view = src.step(src.init(2), frames, POSES, np.ones(2, bool), classes, None)
    assert view.depth.dtype == np.float16
    np.testing.assert_allclose(view.depth, bin_centres(MCFG)[1], atol=0.01)  # the forced bin


def test_target_evidence_adds_the_memory_s_lifted_evidence_to_the_class_map(params, frames):  # noqa: F811
    """The readout may keep a class near 0 that the 2D side shows (its bias pushed to -20
    here): with target_evidence the asked classes' map is the larger of the readout's
    probability and the memory's own evidence; masks and the navigable map do not change."""
    from escape_jax.model.lift import class_evidence

    lcfg = MappingConfig.tiny(depth_bins=8, class_embed=True, lift=True, lift_share=True)
    net = mapping.init_params(0, lcfg)
    net["params"]["lift_readout"]["bias"] = jnp.full(cat.NUM_CLASSES, -20.0)
    p = {**params, "mapping": net, "mcfg": lcfg}
    classes = jnp.array([[A, B, -1]] * 2, jnp.int32)
    views, states = {}, {}
    for on in (False, True):
        src = P.Perception("escape", CFG, lcfg.grid_size, lcfg.cell, p, target_evidence=on)
        states[on], views[on] = src.step(src.init(2), frames, POSES, np.ones(2, bool), classes,
                                         None)
    ev = np.asarray(class_evidence(states[True].evidence, lcfg))[..., [A, B]]
    want = np.maximum(views[False].class_map[:, :2], np.moveaxis(ev, -1, 1))
    np.testing.assert_allclose(views[True].class_map[:, :2], want, rtol=1e-6)
    assert (views[True].class_map[:, :2] > views[False].class_map[:, :2] + 0.1).any()
    assert not views[True].class_map[:, 2].any()                        # nothing asked
    for field in ("masks", "navigable", "obstacle", "top"):
        np.testing.assert_array_equal(getattr(views[True], field), getattr(views[False], field))
    with pytest.raises(UserError, match="lift=False"):
        src = P.Perception("escape", CFG, MCFG.grid_size, MCFG.cell, params, target_evidence=True)
        src.step(src.init(2), frames, POSES, np.ones(2, bool), classes, None)


def test_nav_max_reads_the_navigable_layers_as_a_checkpoint_without_the_share(params, frames):  # noqa: F811
    """nav_max: navigable, obstacle and top are those of the same parameters switched to
    lift_share=False (the memory's running maximum alone); class_map, masks and the monitor
    stay the share's. Refused on a checkpoint without the share."""
    lcfg = MappingConfig.tiny(depth_bins=8, class_embed=True, lift=True, lift_share=True)
    net = mapping.init_params(0, lcfg)
    ro = net["params"]["lift_readout"]
    ro["gain"] = jnp.full(cat.NUM_CLASSES, 40.0)    # a class is on where its evidence > 0.05:
    ro["bias"] = jnp.full(cat.NUM_CLASSES, -2.0)    # about the median lifted evidence here
    classes = jnp.array([[A, B, -1]] * 2, jnp.int32)

    def view(cfg, **kw):
        p = {**params, "mapping": net, "mcfg": cfg}
        src = P.Perception("escape", CFG, cfg.grid_size, cfg.cell, p, **kw)
        return src.step(src.init(2), frames, POSES, np.ones(2, bool), classes, None)[1]

    share, plain = view(lcfg), view(dataclasses.replace(lcfg, lift_share=False))
    mixed = view(lcfg, nav_max=True)
    for field in ("navigable", "obstacle", "top"):
        np.testing.assert_array_equal(getattr(mixed, field), getattr(plain, field))
    assert any(not np.array_equal(getattr(share, f), getattr(plain, f))
               for f in ("navigable", "obstacle", "top"))   # the two reads differ here
    for field in ("class_map", "masks", "manipulable"):
        np.testing.assert_array_equal(getattr(mixed, field), getattr(share, field))
    with pytest.raises(UserError, match="lift_share=False"):
        view(dataclasses.replace(lcfg, lift_share=False), nav_max=True)

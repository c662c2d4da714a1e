"""The depth cue: bins, the histogram target, the loss, OME's anchor weights, the camera-relative
geometry and the switches that use them."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from escape_jax import mapping
from escape_jax.errors import UserError
from escape_jax.model.config import MappingConfig
from escape_jax.model.depth import (anchor_evidence, anchor_weights, bin_centres, depth_loss,
                                    depth_target, point_evidence, soft_bins)
from escape_jax.model.esm import GEO_FEATURES, cell_geometry, cell_projection

CFG = MappingConfig.tiny(depth_bins=8, depth_max=4.0)      # bins 0.5 m wide, centres .25..3.75


def test_soft_bins_split_between_neighbouring_centres_and_clamp():
    np.testing.assert_allclose(bin_centres(CFG), np.arange(8) * 0.5 + 0.25)
    w = np.asarray(soft_bins(jnp.array([0.25, 1.0, 9.0, 0.0]), CFG))
    np.testing.assert_allclose(w.sum(-1), 1.0, atol=1e-6)
    assert w[0, 0] == 1.0 and w[2, 7] == 1.0 and w[3, 0] == 1.0
    np.testing.assert_allclose(w[1, 1:3], [0.5, 0.5])        # 1.0 m: halfway 0.75 .. 1.25


def test_depth_target_is_each_feature_pixels_histogram():
    depth = jnp.concatenate([jnp.full((8, 16), 0.25), jnp.full((8, 16), 3.75)])
    t = np.asarray(depth_target(depth, (2, 2), CFG))
    np.testing.assert_allclose(t.sum(-1), 1.0, atol=1e-5)
    np.testing.assert_allclose(t[0, :, 0], 1.0, atol=1e-5)
    np.testing.assert_allclose(t[1, :, 7], 1.0, atol=1e-5)
    perfect = jnp.log(jnp.asarray(t) + 1e-9)
    assert float(depth_loss(perfect, depth, CFG)) < 1e-4 < float(
        depth_loss(jnp.zeros((2, 2, 8)), depth, CFG))


def test_anchor_weights_read_the_share_at_the_anchors_depth():
    """Every pixel certain of 1.25 m: an anchor at 1.25 m gets 1, one at 1.0 m a half (soft
    bins), one at 3 m nothing, one off the image nothing."""
    logits = jnp.full((4, 4, 8), -30.0).at[..., 2].set(30.0)
    uv = jnp.array([[[0.5, 0.5], [0.3, 0.6], [0.5, 0.5], [1.7, 0.5]]])
    depth = jnp.array([[1.25, 1.0, 3.0, 1.25]])
    w = np.asarray(anchor_weights(logits, uv, depth, CFG))
    np.testing.assert_allclose(w, [[1.0, 0.5, 0.0, 0.0]], atol=1e-5)


def test_anchor_evidence_tells_hit_hidden_and_free_space_apart():
    """Pixels certain of 1.25 m: an anchor at 1.25 m is hit, one at 3 m hidden behind the
    surface, one at 0.5 m free space in front of it, one at 1.0 m half hit, half free."""
    logits = jnp.full((4, 4, 8), -30.0).at[..., 2].set(30.0)
    uv = jnp.full((1, 4, 2), 0.5)
    ev = np.asarray(anchor_evidence(logits, uv, jnp.array([[1.25, 3.0, 0.5, 1.0]]), CFG))
    np.testing.assert_allclose(ev[0], [[1, 0], [0, 1], [0, 0], [0.5, 0]], atol=1e-5)


def test_cell_geometry_agrees_with_the_projection():
    pose = jnp.array([0.25, -0.5, 90.0, 30.0])
    geo, probe_uv, depth = cell_geometry(CFG, pose, jnp.zeros(2))
    uv, valid = cell_projection(CFG, pose, jnp.zeros(2))
    d = CFG.n_ref
    assert geo.shape == (CFG.num_cells, GEO_FEATURES + 4 * d) and depth.shape == (CFG.num_cells, d + 1)
    np.testing.assert_allclose(np.asarray(probe_uv[:, :d]), np.asarray(uv), atol=1e-6)
    # the floor probe lies below the lowest anchor: lower in the image (larger v) when seen
    floor_seen = np.asarray(valid)[:, 0] & (np.asarray(probe_uv)[:, d, 1] < 1)
    assert floor_seen.any() and (np.asarray(probe_uv)[floor_seen, d, 1]
                                 > np.asarray(uv)[floor_seen, 0, 1]).all()
    per = np.asarray(geo[:, GEO_FEATURES:]).reshape(-1, d, 4)
    np.testing.assert_array_equal(per[..., 2] > 0.5, np.asarray(valid))
    inside = np.asarray(valid)
    np.testing.assert_allclose(per[..., :2][inside], np.asarray(uv)[inside] - 0.5, atol=1e-6)
    assert (np.asarray(depth)[:, :d][inside] > 0).all()
    # yaw 90 faces +x: the cell 1 m along +x (4 cells) lies 1 m ahead, 0 to the side
    g = CFG.grid_size
    ahead = (g // 2 + 1 + 4) * g + (g // 2 - 2)             # world (1.25, -0.5) = pose + (1, 0)
    np.testing.assert_allclose(np.asarray(geo[ahead, :3]), [0.5, 0.0, 0.5], atol=1e-6)


def test_point_evidence_is_a_narrow_triangle_around_the_expected_depth():
    """Pixels certain of 1.25 m, lift_width 0.25 m: a probe at 1.25 m gets 1, at 1.125 m a
    half, at 1.0 m (half a bin off, where the bins' triangle still gives 0.5) nothing; off the
    image and behind the camera nothing."""
    cfg = MappingConfig.tiny(depth_bins=8, depth_max=4.0, lift_width=0.25)
    logits = jnp.full((4, 4, 8), -30.0).at[..., 2].set(30.0)
    uv = jnp.array([[[0.5, 0.5], [0.3, 0.6], [0.5, 0.5], [1.7, 0.5], [0.5, 0.5]]])
    depth = jnp.array([[1.25, 1.125, 1.0, 1.25, -1.25]])
    w = np.asarray(point_evidence(logits, uv, depth, cfg))
    np.testing.assert_allclose(w, [[1.0, 0.5, 0.0, 0.0, 0.0]], atol=1e-5)
    with pytest.raises(UserError, match="lift_width"):
        MappingConfig.tiny(lift_width=-1.0)


def test_switches_keep_params_apart_and_validate():
    base = jax.tree.map(jnp.shape, mapping.init_params(0, MappingConfig.tiny()))
    new = jax.tree.map(jnp.shape, mapping.init_params(0, MappingConfig.tiny(
        shared_query=True, ome_geometry=True, depth_bins=8, depth_weighting=True)))
    assert new["params"]["queries"] == (1, 16) and base["params"]["queries"] == (256, 16)
    assert "depth_head" in new["params"] and "depth_head" not in base["params"]
    assert "geo_fc1" in new["params"]["encoder"]["layer0"]["ome"]
    with pytest.raises(UserError, match="depth_bins"):
        MappingConfig.tiny(depth_weighting=True)
    with pytest.raises(UserError, match="ome_geometry"):
        MappingConfig.tiny(depth_bins=4, depth_evidence=True)


def test_mapping_step_with_every_switch_reads_the_frame_and_gives_depth_logits():
    cfg = MappingConfig.tiny(shared_query=True, ome_geometry=True, depth_bins=8,
                             depth_weighting=True, depth_evidence=True)
    params = mapping.init_params(0, cfg)
    mem = mapping.init_memory(params, cfg)
    frame = jax.random.randint(jax.random.key(0), (32, 32, 3), 0, 255).astype(jnp.uint8)
    step = lambda rgb: mapping.mapping_step(params, mem, mapping.observation(rgb, 0, 0, 0, 30))
    (m1, out), (m0, _) = step(frame), step(jnp.zeros_like(frame))
    assert out.depth_logits.shape == (4, 4, 8)
    visible = np.asarray(out.visible).reshape(-1)
    diff = np.abs(np.asarray(m1.features - m0.features)).reshape(-1, cfg.embed_dim).sum(-1)
    assert visible.sum() > 20 and (diff[visible] > 1e-3).mean() > 0.9
    assert np.allclose(diff[~visible], 0.0, atol=1e-5)

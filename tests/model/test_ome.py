"""OME: the fixed-capacity cell selection equals dense attention whenever it holds every
visible cell, and drops the farthest ones when it does not."""

import jax
import jax.numpy as jnp
import numpy as np

from escape_jax.model.config import MappingConfig
from escape_jax.model.esm import camera_distance, cell_projection
from escape_jax.model.ome import OME, select_cells

CFG = MappingConfig.tiny()


def test_selected_cells_match_dense_and_overflow_drops_farthest():
    pose = jnp.array([0.0, 0.0, 0.0, 30.0])
    uv, valid = cell_projection(CFG, pose, jnp.zeros(2))
    hit = valid.any(-1)
    dist = camera_distance(CFG, pose, jnp.zeros(2))
    n, c = CFG.num_cells, CFG.embed_dim
    keys = jax.random.split(jax.random.key(0), 4)
    query = jax.random.normal(keys[0], (n, c))
    levels = [jax.random.normal(k, (h, w, c)) for k, (h, w) in zip(keys[1:], CFG.feature_shapes())]
    ome = OME(CFG)
    params = ome.init(jax.random.key(1), query, levels, uv, hit)
    run = jax.jit(lambda sel: ome.apply(params, query, levels, uv, hit, sel))
    dense = run(None)
    visible = int(hit.sum())
    assert 0 < visible < n
    roomy = run(select_cells(hit, dist, visible + 5))
    np.testing.assert_allclose(roomy, dense, atol=1e-5)
    tight_sel = select_cells(hit, dist, visible - 3)
    tight = run(tight_sel)
    kept = np.zeros(n, bool)
    kept[np.asarray(tight_sel)] = True
    dropped = np.asarray(hit) & ~kept
    assert dropped.sum() == 3
    assert np.asarray(dist)[dropped].min() >= np.asarray(dist)[kept & np.asarray(hit)].max()
    bias = np.asarray(params["params"]["output_proj"]["bias"])
    np.testing.assert_allclose(np.asarray(tight)[dropped], np.broadcast_to(bias, (3, c)), atol=1e-6)
    np.testing.assert_allclose(np.asarray(tight)[kept], np.asarray(dense)[kept], atol=1e-5)


def test_zero_ring_and_strong_anchor_prior_read_each_head_at_its_own_anchor():
    """ome_ring=0 puts every sample on its anchor; a strong ome_anchor_prior makes head h read
    anchor h alone: the output must equal sampling each level at that anchor, averaged."""
    from escape_jax.model.deform_attn import ms_deform_attn
    cfg = MappingConfig.tiny(ome_ring=0.0, ome_anchor_prior=60.0, num_heads=2, n_ref=2)
    pose = jnp.array([0.0, 0.0, 0.0, 30.0])
    uv, valid = cell_projection(cfg, pose, jnp.zeros(2))
    hit = valid.any(-1)
    n, c, m = cfg.num_cells, cfg.embed_dim, cfg.num_heads
    keys = jax.random.split(jax.random.key(2), 4)
    query = jax.random.normal(keys[0], (n, c))
    shapes = cfg.feature_shapes()
    levels = [jax.random.normal(k, (h, w, c)) for k, (h, w) in zip(keys[1:], shapes)]
    ome = OME(cfg)
    params = ome.init(jax.random.key(3), query, levels, uv, hit)
    p = params["params"]
    # learned offsets (a random kernel) are scaled away by the ring; random attention biases
    # on the other anchors are swamped by the prior
    p["sampling_offsets"]["kernel"] = jax.random.normal(keys[0], p["sampling_offsets"]["kernel"].shape)
    p["attention_weights"]["bias"] = jax.random.normal(keys[1], p["attention_weights"]["bias"].shape)
    own = np.asarray(jnp.broadcast_to(jnp.eye(m, cfg.n_ref, dtype=bool)[:, None, None], (m, 3, 1, 2)))
    p["attention_weights"]["bias"] = jnp.where(own.reshape(-1), 0.0, p["attention_weights"]["bias"])
    got = ome.apply({"params": p}, query, levels, uv, hit)
    flat = jnp.concatenate([f.reshape(-1, c) + p["level_embed"][i] for i, f in enumerate(levels)])
    value = (flat @ p["value_proj"]["kernel"] + p["value_proj"]["bias"]).reshape(-1, m, c // m)
    loc = jnp.broadcast_to(jnp.stack([uv[:, h % cfg.n_ref] for h in range(m)], 1)[:, :, None, None],
                           (n, m, len(shapes), 1, 2))
    w = jnp.full((n, m, len(shapes), 1), 1.0 / len(shapes))
    want = ms_deform_attn(value[None], shapes, loc[None], w[None])[0] * hit[:, None]
    want = want @ p["output_proj"]["kernel"] + p["output_proj"]["bias"]
    np.testing.assert_allclose(np.asarray(got), np.asarray(want), atol=1e-4)
    plain = OME(MappingConfig.tiny(num_heads=2, n_ref=2)).apply({"params": p}, query, levels, uv, hit)
    assert np.abs(np.asarray(plain) - np.asarray(want)).max() > 1e-2   # the switches matter

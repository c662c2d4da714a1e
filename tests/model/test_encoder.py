"""The memory encoder: learned row/column positions, post-norm outputs, and the ablation
switches that cut the frame (use_ome) or the previous memory (use_mru) out."""

import jax
import jax.numpy as jnp
import numpy as np

from escape_jax.model.config import MappingConfig
from escape_jax.model.encoder import Encoder, PositionEmbedding
from escape_jax.model.esm import cell_projection


def _inputs(cfg, seed=0):
    uv, valid = cell_projection(cfg, jnp.array([0.0, 0.0, 0.0, 30.0]), jnp.zeros(2))
    k = jax.random.split(jax.random.key(seed), 5)
    n, c = cfg.num_cells, cfg.embed_dim
    levels = [jax.random.normal(kk, (h, w, c)) for kk, (h, w) in zip(k[2:], cfg.feature_shapes())]
    return jax.random.normal(k[0], (n, c)), jax.random.normal(k[1], (n, c)), levels, uv, valid.any(-1)


def test_position_of_cell_ix_iz_is_column_then_row():
    cfg = MappingConfig.tiny()
    emb = PositionEmbedding(cfg)
    params = emb.init(jax.random.key(0))
    pos, p = np.asarray(emb.apply(params)), params["params"]
    g, half = cfg.grid_size, cfg.embed_dim // 2
    ix, iz = 3, 11
    np.testing.assert_array_equal(pos[ix * g + iz, :half], np.asarray(p["col"][iz]))
    np.testing.assert_array_equal(pos[ix * g + iz, half:], np.asarray(p["row"][ix]))


def _run(cfg, q, prev, levels, uv, hit, params=None):
    enc = Encoder(cfg)
    params = params or enc.init(jax.random.key(1), q, prev, levels, uv, hit)
    return np.asarray(enc.apply(params, q, prev, levels, uv, hit)), params


def test_outputs_are_layer_normed_and_use_frame_and_memory():
    cfg = MappingConfig.tiny()
    q, prev, levels, uv, hit = _inputs(cfg)
    out, params = _run(cfg, q, prev, levels, uv, hit)
    np.testing.assert_allclose(out.mean(-1), 0.0, atol=1e-4)
    np.testing.assert_allclose(out.std(-1), 1.0, atol=1e-2)
    other = [x + 1.0 for x in levels]
    assert not np.allclose(_run(cfg, q, prev, other, uv, hit, params)[0], out, atol=1e-4)
    assert not np.allclose(_run(cfg, q, -prev, levels, uv, hit, params)[0], out, atol=1e-4)


def test_ablations_cut_the_frame_or_the_memory_out():
    for switch, moved in (("use_ome", "levels"), ("use_mru", "prev")):
        cfg = MappingConfig.tiny(**{switch: False})
        q, prev, levels, uv, hit = _inputs(cfg)
        out, params = _run(cfg, q, prev, levels, uv, hit)
        assert not any(switch[4:] in name for name in params["params"]["layer0"])
        if moved == "levels":
            again = _run(cfg, q, prev, [x * 0 for x in levels], uv, hit, params)[0]
        else:
            again = _run(cfg, q, prev * 0, levels, uv, hit, params)[0]
        np.testing.assert_allclose(again, out, atol=1e-6)

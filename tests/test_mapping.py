"""The mapping step: shapes per preset, projection -> sampling, jit/scan/vmap, memory, grads."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from escape_jax import geometry
from escape_jax import mapping as mp
from escape_jax.model.config import MappingConfig
from escape_jax.model.deform_attn import ms_deform_attn
from escape_jax.model.esm import cell_projection

CFG = MappingConfig.tiny()
SCAN = jax.jit(mp.scan_episode)   # one compile shared by the tests (same config and T)
T = 6
POSES = jnp.array([[0.0, 0.0, 0.0, 30.0]] + [[0.0, 0.0, 180.0, 30.0]] * 4 + [[0.25, 0.0, 180.0, 0.0]])


@pytest.fixture(scope="module")
def params():
    return mp.init_params(0, CFG)


def frames(seed, t, size=32):
    rng = np.random.default_rng(seed)
    return jnp.asarray(rng.integers(0, 256, size=(t, size, size, 3), dtype=np.uint8))


def test_step_shapes_tiny(params):
    mem = mp.init_memory(params, CFG, origin=(1.0, 2.0))
    obs = mp.observation(frames(0, 1)[0], 1.0, 2.0, 90.0, 30.0)
    new, out = mp.mapping_step(params, mem, obs)
    g = CFG.grid_size
    assert new.features.shape == (g, g, CFG.embed_dim) and int(new.t) == 1
    assert out.map_logits.shape == (g, g, 87) and out.visible.shape == (g, g)
    assert out.feat2d.shape == (4, 4, CFG.mask_dim)
    assert 0 < int(out.visible.sum()) < g * g
    masks = mp.grounding(params, new, out, jnp.array([3, 5]), size=64)
    assert masks.shape == (2, 64, 64) and bool(jnp.all(jnp.isfinite(masks)))


@pytest.mark.parametrize("name,size,feat,kw", [("cpu", 128, 16, {}), ("paper", 300, 38, {}),
                                                ("cpu", 128, 32, {"fine_masks": True})])
def test_step_shapes_big_presets_eval_shape(name, size, feat, kw):
    cfg = MappingConfig.preset(name, **kw)
    p = jax.eval_shape(lambda: mp.init_params(0, cfg))
    mem = jax.eval_shape(lambda pp: mp.init_memory(pp, cfg), p)
    obs = mp.Observation(rgb=jax.ShapeDtypeStruct((300, 300, 3), jnp.uint8),
                         pose=jax.ShapeDtypeStruct((4,), jnp.float32))
    new, out = jax.eval_shape(mp.mapping_step, p, mem, obs)
    assert new.features.shape == (100, 100, cfg.embed_dim)
    assert out.map_logits.shape == (100, 100, 87) and out.feat2d.shape == (feat, feat, cfg.mask_dim)
    assert cfg.feature_shapes()[0] == (feat // (2 if cfg.fine_masks else 1),) * 2


@pytest.mark.parametrize("grid", [80, 120])
def test_grid_ablation_keeps_extent(grid):
    cfg = MappingConfig.cpu(grid_size=grid)
    assert cfg.cell * grid == pytest.approx(25.0)
    p = jax.eval_shape(lambda: mp.init_params(0, cfg))
    assert p["params"]["queries"].shape == (grid * grid, cfg.embed_dim)


def test_projected_point_is_sampled_at_its_feature():
    """A world point projected with the camera model and sampled with deformable attention
    returns exactly the feature of the level cell it falls in (at that cell's centre)."""
    size, h = 32, 4
    feat = jnp.arange(h * h, dtype=jnp.float32).reshape(1, h * h, 1, 1)
    pose = (0.5, -1.0, 90.0, 30.0)
    axes = np.asarray(geometry.camera_axes(pose[2], pose[3]))
    f = geometry.focal_length(size)
    col, row = 3, 1                                   # level cell -> its centre pixel ray
    u, v = (col + 0.5) * size / h, (row + 0.5) * size / h
    ray = np.array([(u - size / 2) / f, (v - size / 2) / f, 1.0]) @ axes
    point = np.array([pose[0], 1.576, pose[1]]) + 2.0 * ray
    proj = geometry.projection_matrix(*pose, size=size)
    uv, ok = geometry.project(jnp.asarray(point, jnp.float32), proj, size)
    assert bool(ok)
    out = ms_deform_attn(feat, ((h, h),), uv.reshape(1, 1, 1, 1, 1, 2), jnp.ones((1, 1, 1, 1, 1)))
    assert float(out[0, 0, 0]) == pytest.approx(row * h + col, abs=1e-3)


def test_cells_in_front_are_visible():
    cfg = CFG
    uv, valid = cell_projection(cfg, jnp.array([0.0, 0.0, 0.0, 30.0]), jnp.zeros(2))
    hit = np.asarray(valid.any(-1)).reshape(cfg.grid_size, cfg.grid_size)
    c = cfg.grid_size // 2
    assert hit[c, c + 4] and not hit[c, c - 4]       # 1 m ahead (+z) yes, 1 m behind no
    assert not hit[c + 6, c + 1]                      # far to the right of a 60-degree cone


def test_jit_scan_vmap_match_python_loop(params):
    rgb = frames(1, T)
    mem = mp.init_memory(params, CFG)
    loop_logits = []
    m = mem
    for i in range(T):
        m, out = mp.mapping_step(params, m, mp.Observation(rgb=rgb[i], pose=POSES[i]))
        loop_logits.append(out.map_logits)
    final, outs = SCAN(params, mem, rgb, POSES)
    np.testing.assert_allclose(outs.map_logits, jnp.stack(loop_logits), atol=1e-4)
    np.testing.assert_allclose(final.features, m.features, atol=1e-4)
    mems = jax.tree.map(lambda x: jnp.stack([x, x]), mem)
    batch = jax.jit(jax.vmap(mp.scan_episode, in_axes=(None, 0, 0, 0)))(
        params, mems, jnp.stack([rgb, frames(2, T)]), jnp.stack([POSES, POSES]))
    np.testing.assert_allclose(batch[1].map_logits[0], outs.map_logits, atol=1e-4)
    assert float(jnp.abs(batch[1].map_logits[1] - outs.map_logits).max()) > 1e-3


def _remember(cfg, p):
    """Two episodes that differ only in frame 0 (which sees cell `c`), then look away 5 times."""
    mem = mp.init_memory(p, cfg)
    rest = frames(5, T - 1)
    a = jnp.concatenate([frames(3, 1), rest])
    b = jnp.concatenate([frames(4, 1), rest])
    fa, oa = SCAN(p, mem, a, POSES)
    fb, _ = SCAN(p, mem, b, POSES)
    c = cfg.grid_size // 2
    cell = (c, c + 3)                                  # 0.75 m ahead at step 0
    assert bool(oa.visible[0][cell]) and not bool(oa.visible[5][cell])
    return float(jnp.abs(fa.features[cell] - fb.features[cell]).max())


def test_memory_remembers_with_mru_and_forgets_without(params):
    assert _remember(CFG, params) > 1e-5   # decays at random init, but only MRU carries it
    cfg = MappingConfig.tiny(use_mru=False)
    assert _remember(cfg, mp.init_params(0, cfg)) == 0.0


def test_without_ome_frame_stays_out_and_static_queries_ignore_memory():
    """One config for two ablations: "w/o OME" and "w/ SQ" (each checked on its own effect)."""
    cfg = MappingConfig.tiny(use_ome=False, static_queries=True)
    p = mp.init_params(1, cfg)
    assert "ome" not in p["params"]["encoder"]["layer0"]
    assert "static_queries" in p["params"]["grounder"] and "mlp1" not in p["params"]["grounder"]
    mem = mp.init_memory(p, cfg)
    pose = jnp.array([0.0, 0.0, 0.0, 30.0])
    a, out = mp.mapping_step(p, mem, mp.Observation(rgb=frames(6, 1)[0], pose=pose))
    b, _ = mp.mapping_step(p, mem, mp.Observation(rgb=frames(7, 1)[0], pose=pose))
    assert float(jnp.abs(a.features - b.features).max()) == 0.0
    m1 = mp.grounding(p, a, out, jnp.array([4]))
    m2 = mp.grounding(p, a.replace(features=a.features * 0.0), out, jnp.array([4]))
    np.testing.assert_array_equal(m1, m2)


def test_gradients_reach_every_parameter(params):
    obs = mp.Observation(rgb=frames(8, 1)[0], pose=POSES[0])

    def loss(p):
        mem = mp.init_memory(p, CFG)      # M_{-1} = the learned queries, so MRU sees them too
        new, out = mp.mapping_step(p, mem, obs, rng=jax.random.key(0))
        # class 0 predicted in one cell, class 1 nowhere: pooling and the absent vector both run
        logits = jnp.full_like(out.map_logits, -5.0).at[3, 4, 0].set(5.0)
        masks = mp.grounding(p, new, out.replace(map_logits=logits), jnp.array([0, 1]))
        return jnp.mean(out.map_logits ** 2) + jnp.mean(jax.nn.sigmoid(masks))

    # the offset/weight kernels start at zero (Deformable-DETR's init), which blocks the
    # gradient to their inputs (the position tables) at exactly the init: perturb first
    @jax.jit
    def perturb(tree):
        leaves, treedef = jax.tree.flatten(tree)
        keys = jax.random.split(jax.random.key(1), len(leaves))
        return jax.tree.unflatten(treedef, [x + 1e-2 * jax.random.normal(k, x.shape)
                                            for x, k in zip(leaves, keys)])

    noisy = perturb(params)
    fast = {"xla_backend_optimization_level": 0, "xla_llvm_disable_expensive_passes": True}
    grads = jax.jit(jax.grad(loss)).lower(noisy).compile(compiler_options=fast)(noisy)
    flat = jax.tree_util.tree_flatten_with_path(grads)[0]
    flat = [(k, np.asarray(g)) for k, g in flat]       # numpy: no per-shape eager compiles
    dead = [jax.tree_util.keystr(k) for k, g in flat if not np.any(g != 0)]
    assert not dead, f"no gradient reaches {dead}"
    assert all(np.all(np.isfinite(g)) for _, g in flat)


def test_same_seed_same_params_and_bad_inputs_raise(params):
    again = mp.init_params(0, CFG)
    assert all(np.array_equal(x, y) for x, y in zip(jax.tree.leaves(params), jax.tree.leaves(again)))
    mem = mp.init_memory(params, CFG)
    with pytest.raises(ValueError, match="square HxWx3"):
        mp.mapping_step(params, mem, mp.observation(jnp.zeros((32, 32, 4)), 0, 0, 0, 0))
    with pytest.raises(ValueError, match="square HxWx3"):
        mp.mapping_step(params, mem, mp.observation(jnp.zeros((32, 40, 3)), 0, 0, 0, 0))
    with pytest.raises(ValueError, match="pose"):
        mp.mapping_step(params, mem, mp.Observation(rgb=jnp.zeros((32, 32, 3)), pose=jnp.zeros(3)))
    with pytest.raises(ValueError, match="frames"):
        mp.scan_episode(params, mem, jnp.zeros((2, 32, 32, 3)), jnp.zeros((3, 4)))
    with pytest.raises(ValueError, match="unknown config key"):
        MappingConfig.tiny(grid=80)
    with pytest.raises(ValueError, match="divisible"):
        MappingConfig.tiny(num_heads=3)
    with pytest.raises(TypeError, match="seed"):
        mp.init_params(jax.random.key(0), CFG)

"""Lifted class evidence (`MappingConfig.lift`): what each probe reads, the running maximum in
the memory, its geometry (moving the grid's origin by whole cells moves the evidence by the same
cells), reading only the reachable cells (`lift_slots`: exact, and enough for the shipped
camera) and the config's checks."""

import dataclasses

import jax.numpy as jnp
import numpy as np
import pytest

from escape_jax import mapping
from escape_jax.errors import UserError
from escape_jax.model.config import MappingConfig
from escape_jax.model.esm import cell_geometry, lift_probes
from escape_jax.model.deform_attn import sample_at
from escape_jax.model.lift import (accumulate, cell_evidence, class_evidence, evidence_channels,
                                   reachable)

CFG = MappingConfig.tiny(depth_bins=8, class_embed=True, lift=True)


def test_probes_read_the_class_under_them_scaled_by_the_depth_share():
    """Left half of a 4x4 class map is class 2 (logit +20), the right half class 5: a probe on
    the left with full depth share sees class 2, one with none sees nothing, and a cell takes
    its best probe."""
    logits = jnp.full((4, 4, 8), -20.0)
    logits = logits.at[:, :2, 2].set(20.0).at[:, 2:, 5].set(20.0)
    uv = jnp.array([[[0.2, 0.5], [0.8, 0.5]],          # cell 0: a left and a right probe
                    [[0.2, 0.5], [-1.0, 0.5]]])        # cell 1: left, and one off the image
    at = jnp.array([[1.0, 0.25], [0.0, 1.0]])
    e = np.asarray(cell_evidence(logits, at, uv, CFG))
    np.testing.assert_allclose(e[0, [2, 5]], [1.0, 0.25], atol=1e-4)
    assert e[1].max() < 1e-4                            # no share on the image, nothing off it
    off = np.asarray(sample_at(jnp.ones((4, 4, 1)), uv))[1, 1]
    assert off == 0.0


def test_a_winning_class_alone_is_evidenced_with_lift_winner():
    """A pixel sure of class 2 (logit 20) and nearly sure of class 5 (logit 10): by their
    sigmoids both are evidenced; with `lift_winner` (FILM's argmax) class 2 alone, and with a
    margin of 15 logits both again (class 0, at -20, still not)."""
    logits = jnp.full((4, 4, 8), -20.0).at[..., 2].set(20.0).at[..., 5].set(10.0)
    uv, at = jnp.full((1, 1, 2), 0.5), jnp.ones((1, 1))
    both = np.asarray(cell_evidence(logits, at, uv, CFG))[0]
    one = np.asarray(cell_evidence(logits, at, uv, dataclasses.replace(CFG, lift_winner=True)))[0]
    np.testing.assert_allclose(both[[2, 5]], [1.0, 1.0], atol=1e-4)
    np.testing.assert_allclose(one[[2, 5]], [1.0, 0.0], atol=1e-4)
    near = cell_evidence(logits, at, uv, dataclasses.replace(CFG, lift_winner=True,
                                                             lift_winner_margin=15.0))
    np.testing.assert_allclose(np.asarray(near)[0, [2, 5, 0]], [1.0, 1.0, 0.0], atol=1e-4)
    with pytest.raises(UserError, match="lift_winner_margin"):
        dataclasses.replace(CFG, lift_winner_margin=-1.0)


def test_lift_heights_and_columns_are_the_lifts_own_probes():
    """With as many lift heights as OME's anchors the lift's probes are cell_geometry's (so
    the evidence is the same); more heights give more probes; 2 x 2 columns read the cell at
    quarter-cell offsets; bad counts are refused."""
    pose, origin = jnp.array([0.3, -0.2, 40.0, 30.0]), jnp.zeros(2)
    same = dataclasses.replace(CFG, lift_heights=CFG.n_ref)
    _, uv, depth = cell_geometry(CFG, pose, origin)
    luv, ldepth = lift_probes(same, pose, origin)
    np.testing.assert_allclose(np.asarray(luv), np.asarray(uv), atol=1e-6)
    np.testing.assert_allclose(np.asarray(ldepth), np.asarray(depth), atol=1e-6)
    assert lift_probes(dataclasses.replace(CFG, lift_heights=12), pose, origin)[0].shape[1] == 13
    # 2 x 2 columns: the first column's probes are those of the cell moved by a quarter cell
    cols = lift_probes(dataclasses.replace(same, lift_columns=2), pose, origin)[0]
    q = -CFG.cell / 4
    moved = lift_probes(same, pose, origin + jnp.array([q, q]))[0]
    assert cols.shape[1] == 4 * (CFG.n_ref + 1)
    np.testing.assert_allclose(np.asarray(cols[:, :CFG.n_ref + 1]), np.asarray(moved), atol=1e-6)
    params = mapping.init_params(2, CFG)
    obs = mapping.observation(_frame(4), 0.3, -0.2, 40.0, 30.0)
    ev = [np.asarray(mapping.mapping_step(params, mapping.init_memory(params, c), obs)[0].evidence)
          for c in (CFG, same)]
    np.testing.assert_allclose(ev[1], ev[0], atol=1e-6)
    assert ev[0].max() > 0.05
    with pytest.raises(UserError, match="lift_heights"):
        dataclasses.replace(CFG, lift_heights=-1)
    with pytest.raises(UserError, match="lift_columns"):
        dataclasses.replace(CFG, lift_columns=0)


def _frame(seed):
    return np.random.default_rng(seed).integers(0, 255, (32, 32, 3), np.uint8)


@pytest.mark.parametrize("width", [0.0, 2.0])   # an untrained head expects ~3 m
def test_the_memory_keeps_the_running_maximum_and_unseen_cells_stay_empty(width):
    cfg = dataclasses.replace(CFG, lift_width=width)       # the bins' share / point depth
    params = mapping.init_params(0, cfg)
    mem = mapping.init_memory(params, cfg)
    assert mem.evidence.shape == (16, 16, 87) and float(mem.evidence.max()) == 0.0
    seen, in_view = [], np.zeros(256, bool)
    for t, yaw in enumerate((0.0, 90.0, 180.0)):
        obs = mapping.observation(_frame(t), 0.0, 0.0, yaw, 30.0)
        mem, out = mapping.mapping_step(params, mem, obs)
        seen.append(np.asarray(mem.evidence))
        _, uv, depth = cell_geometry(cfg, obs.pose, mem.origin)
        # bilinear reads reach half a feature pixel (1/8 of a 4-pixel map) past the edge
        uv = np.asarray(uv)
        on = np.all((uv > -0.125) & (uv < 1.125), -1) & (np.asarray(depth) > 0)
        in_view |= on.any(-1)
    assert np.all(seen[1] >= seen[0]) and np.all(seen[2] >= seen[1])
    assert (seen[1] > seen[0] + 1e-3).any()            # the turn saw new cells
    never = ~in_view.reshape(16, 16)
    assert never.any() and seen[2][never].max() == 0.0


def test_moving_the_origin_by_whole_cells_moves_the_evidence_with_it():
    params = mapping.init_params(1, CFG)
    obs = mapping.observation(_frame(5), 0.3, -0.2, 40.0, 30.0)
    a, _ = mapping.mapping_step(params, mapping.init_memory(params, CFG, (0.0, 0.0)), obs)
    b, _ = mapping.mapping_step(params, mapping.init_memory(params, CFG, (0.5, -0.25)), obs)
    ea, eb = np.asarray(a.evidence), np.asarray(b.evidence)
    # origin +2 cells in x, -1 in z: world cell [i, j] of `a` is [i - 2, j + 1] of `b`
    np.testing.assert_allclose(eb[1:14, 1:15], ea[3:16, 0:14], atol=1e-5)
    assert ea.max() > 0.05


def test_lift_without_its_inputs_is_refused():
    with pytest.raises(UserError, match="depth_bins"):
        MappingConfig.tiny(class_embed=True, lift=True)
    with pytest.raises(UserError, match="class_embed"):
        MappingConfig.tiny(depth_bins=8, lift=True)
    assert mapping.init_memory(mapping.init_params(0, MappingConfig.tiny()),
                               MappingConfig.tiny()).evidence is None


def test_lift_mean_averages_over_the_frames_that_saw_the_cell():
    """Cell 0 shows class 0 fully, then is seen empty (free space): mean 0.5, where the
    running maximum keeps 1. Cell 1 is hidden in the second frame (seen 0): it keeps 1."""
    cfg = dataclasses.replace(CFG, lift_mean=True)
    assert evidence_channels(cfg) == 88 and evidence_channels(CFG) == 87
    e = jnp.zeros((2, 88))
    first = jnp.zeros((2, 87)).at[:, 0].set(1.0)
    e = accumulate(e, first, jnp.ones(2), cfg)
    e = accumulate(e, jnp.zeros((2, 87)), jnp.array([1.0, 0.0]), cfg)
    np.testing.assert_allclose(np.asarray(e[:, 0]), [0.5, 1.0], atol=1e-6)
    np.testing.assert_allclose(np.asarray(e[:, 87]), [2.0, 1.0], atol=1e-6)
    never = accumulate(jnp.zeros((1, 88)), jnp.zeros((1, 87)), jnp.zeros(1), cfg)
    assert float(jnp.abs(never).max()) == 0.0
    np.testing.assert_allclose(np.asarray(accumulate(jnp.ones((2, 87)), first * 0, None, CFG)), 1.0)
    params = mapping.init_params(0, cfg)
    mem, out = mapping.mapping_step(params, mapping.init_memory(params, cfg),
                                    mapping.observation(_frame(1), 0.0, 0.0, 0.0, 30.0))
    assert mem.evidence.shape == (16, 16, 88) and float(mem.evidence[..., 87].max()) > 0.5
    assert out.map_logits.shape == (16, 16, 87)


def test_lift_share_fades_a_class_other_frames_show_as_something_else():
    """Cell 0 shows class 0 (at 1.0) in one frame and class 1 (at 0.9) in three: the
    readout's evidence for class 0 is its maximum 1 times its share 1 / (1 + 3 x 0.9), class
    1's 0.9 x 2.7 / 3.7.
    Cell 1 only ever shows class 0 (at 0.5): it keeps 0.5. A cell with no evidence reads 0."""
    cfg = dataclasses.replace(CFG, lift_share=True)
    assert evidence_channels(cfg) == 2 * 87 + 1
    e = jnp.zeros((2, 2 * 87 + 1))
    e = accumulate(e, jnp.zeros((2, 87)).at[0, 0].set(1.0).at[1, 0].set(0.5), None, cfg)
    for _ in range(3):
        e = accumulate(e, jnp.zeros((2, 87)).at[0, 1].set(0.9), None, cfg)
    read = np.asarray(class_evidence(e, cfg))
    np.testing.assert_allclose(read[0, :2], [1 / 3.7, 0.9 * 2.7 / 3.7], atol=1e-6)
    np.testing.assert_allclose(read[1, :2], [0.5, 0.0], atol=1e-6)
    assert float(np.abs(np.asarray(class_evidence(jnp.zeros((1, 175)), cfg))).max()) == 0.0
    params = mapping.init_params(0, cfg)
    mem, out = mapping.mapping_step(params, mapping.init_memory(params, cfg),
                                    mapping.observation(_frame(1), 0.0, 0.0, 0.0, 30.0))
    assert mem.evidence.shape == (16, 16, 175) and out.map_logits.shape == (16, 16, 87)
    with pytest.raises(UserError, match="lift_share and lift_mean"):
        dataclasses.replace(cfg, lift_mean=True)


@pytest.mark.parametrize("switches", [dict(lift_heights=6, lift_winner=True),
                                      dict(lift_width=1.0)])
def test_reading_only_the_reachable_cells_is_exact(switches):
    """A 40 x 40 grid (1,600 cells) read through 400 slots gives the same evidence and map as
    every cell read, frame after frame; through 40 slots (fewer than the reachable cells) it
    does not."""
    full = dataclasses.replace(CFG, grid_size=40, map_extent=10.0, lift_slots=0, **switches)
    params = mapping.init_params(0, full)
    runs = {}
    for slots in (0, 400, 40):
        cfg = dataclasses.replace(full, lift_slots=slots)
        mem = mapping.init_memory(params, cfg)
        out = []
        for t, (yaw, hor) in enumerate(((0.0, 30.0), (90.0, 0.0), (200.0, -30.0), (300.0, 60.0))):
            mem, o = mapping.mapping_step(params, mem,
                                          mapping.observation(_frame(t), 0.4, -0.3, yaw, hor))
            out.append((np.asarray(mem.evidence), np.asarray(o.map_logits)))
        runs[slots] = out
    for (e0, m0), (e1, m1) in zip(runs[0], runs[400]):
        np.testing.assert_array_equal(e1, e0)
        np.testing.assert_allclose(m1, m0, atol=1e-6)
    assert runs[0][-1][0].max() > 0.05
    assert np.abs(runs[40][-1][0] - runs[0][-1][0]).max() > 1e-3


def test_the_shipped_camera_reaches_fewer_cells_than_the_slots():
    """Every yaw (5 degrees apart) and horizon of the simulator (-30..60), at sub-cell
    offsets: the cells of 0.25 m whose probes can see evidence number at most ~1,000, under
    the default `lift_slots` (the shipped model's camera, depth bins and 100 x 100 grid); so
    do those of 20 lift heights (`lift_heights`, every 6th of those poses: 21 probes a
    cell make the full sweep cost a minute)."""
    import jax

    from escape_jax.config import SimConfig

    cfg = MappingConfig.cpu(depth_bins=16, depth_max=8.0, fine_masks=True, lift=True,
                            lift_heights=20)
    sim = SimConfig()
    margin = 0.5 / 16                                    # half a pixel of the 16 x 16 depth map

    @jax.jit
    def count(pose):
        _, uv, depth = cell_geometry(cfg, pose, jnp.zeros(2))
        return jnp.sum(reachable(uv, depth, cfg, margin))

    @jax.jit
    def count_heights(pose):
        return jnp.sum(reachable(*lift_probes(cfg, pose, jnp.zeros(2)), cfg, margin))

    rng = np.random.default_rng(0)
    poses = jnp.asarray([(*rng.uniform(-0.5, 0.5, 2), yaw, hor)
                         for hor in range(sim.horizon_min, sim.horizon_max + 1, 5)
                         for yaw in range(0, 360, 5)], jnp.float32)
    counts = np.asarray(jax.vmap(count)(poses))
    assert 900 < counts.max() <= 0.75 * cfg.lift_slots, counts.max()
    heights = np.asarray(jax.lax.map(count_heights, poses[::6], batch_size=38))  # 20 degrees
    assert 900 < heights.max() <= 0.75 * cfg.lift_slots, heights.max()


def test_splat_puts_each_pixel_where_the_map_label_puts_it():
    """Given the same depth image and classes, `lift_splat`'s evidence holds exactly the
    (cell, class) pairs the map label's lifting holds (`sim.labels.update_map_at`, before its
    Floor rule), at a yaw and horizon where the pixels spread over many cells."""
    from escape_jax import categories as cat
    from escape_jax.config import SimConfig
    from escape_jax.model.lift import splat_evidence
    from escape_jax.sim.labels import update_map_at

    cfg = dataclasses.replace(CFG, grid_size=40, map_extent=10.0, lift_splat=24)
    rng = np.random.default_rng(0)
    depth = jnp.asarray(rng.uniform(0.3, 7.0, (24, 24)), jnp.float32)
    classes = np.array([c for c in range(87) if c != cat.FLOOR_CLASS])  # the label's Floor
    semantic = jnp.asarray(rng.choice(classes, (24, 24)), jnp.int32)     # rule: not Floor
    prob = jnp.asarray(np.eye(87, dtype=np.float32)[np.asarray(semantic)])
    pose, origin = jnp.array([0.4, -0.3, 40.0, 20.0]), jnp.array([0.25, 0.5])
    e = np.asarray(splat_evidence(prob, depth, pose, origin, cfg)).reshape(40, 40, 87)
    sim = SimConfig(resolution=24, fov_deg=cfg.fov_deg, camera_height=cfg.camera_height)
    label = np.asarray(update_map_at(jnp.zeros((40, 40, 87), bool), semantic,
                                     jnp.zeros((24, 24), jnp.int32), depth, pose[:2], pose[2],
                                     pose[3], origin, sim, cfg.cell))
    assert label.sum() > 100                          # many cells, many classes
    np.testing.assert_array_equal(e > 0.5, label)
    assert set(np.unique(e)) <= {0.0, 1.0}


def test_lift_splat_is_a_read_of_the_same_parameters():
    """`lift_splat` changes no parameter shape; a step fills cells in view only, moving the
    origin by whole cells moves them, and combining it with the probes' switches is refused."""
    import jax

    cfg = dataclasses.replace(CFG, lift_splat=16, lift_winner=True)
    shapes = [jax.tree.map(jnp.shape, jax.eval_shape(lambda c=c: mapping.init_params(0, c)))
              for c in (CFG, cfg)]
    assert shapes[0] == shapes[1]
    params = mapping.init_params(1, CFG)
    obs = mapping.observation(_frame(5), 0.3, -0.2, 40.0, 30.0)
    a, out = mapping.mapping_step(params, mapping.init_memory(params, cfg, (0.0, 0.0)), obs)
    b, _ = mapping.mapping_step(params, mapping.init_memory(params, cfg, (0.5, -0.25)), obs)
    ea, eb = np.asarray(a.evidence), np.asarray(b.evidence)
    filled = ea.max(-1) > 0
    assert 0 < filled.sum() < filled.size and np.asarray(out.map_logits).shape == (16, 16, 87)
    assert 0 < np.count_nonzero(ea) <= 16 * 16        # a pixel evidences its winner alone
    np.testing.assert_allclose(eb[1:14, 1:15], ea[3:16, 0:14], atol=1e-6)
    for bad in (dict(lift_mean=True), dict(lift_heights=6), dict(lift_splat=-1)):
        with pytest.raises(UserError, match="lift_splat"):
            dataclasses.replace(cfg, **bad)

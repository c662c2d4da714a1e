"""Renderer: camera conventions, box semantics, fast path == brute force, batching, viz."""

import math

import cv2
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from escape_jax import geometry
from escape_jax.categories import CLASSES, OTHER_CLASS, TYPE_ID, type_tables
from escape_jax.config import SimConfig
from escape_jax.sim import render as R
from escape_jax.sim import viz
from escape_jax.sim.builder import SceneBuilder, add_openable
from escape_jax.sim.state import (NUM_TEXTURES, Camera, Primitives, camera, initial_state,
                                  primitives)

S = 41                       # odd on purpose: the centre column's ray has x' = 0 exactly
CFG = SimConfig.tiny(resolution=S, max_boxes=64, max_objects=32)
P, O = CFG.max_boxes, CFG.max_objects
F = 0.5 * S / math.tan(math.radians(30.0))
EYE = 1.5

fast = jax.jit(jax.vmap(R.make_renderer(CFG)))
# tiny chunks force several frame and row passes; with_stats also reports how many were taken
fast_small = jax.jit(jax.vmap(R.make_renderer(CFG, row_chunk=1, frame_chunk=3, with_stats=True)))
reference = jax.jit(jax.vmap(lambda *a: R.render_reference(*a, CFG)))


def prims(boxes, shown=None, hollow=None, tex=None):
    """Primitives from a list of (lo, hi), padded to P; box i is owned by object i % O."""
    n = len(boxes)
    lo = np.zeros((P, 3), np.float32)
    hi = np.ones((P, 3), np.float32)
    for i, (a, b) in enumerate(boxes):
        lo[i], hi[i] = a, b
    sh = np.zeros(P, bool)
    sh[:n] = True if shown is None else shown
    hf = np.full(P, -1, np.int32)
    if hollow is not None:
        hf[:n] = hollow
    tx = np.zeros(P, np.int32)
    tx[:n] = np.arange(n) % NUM_TEXTURES if tex is None else tex
    rng = np.random.default_rng(n)
    return Primitives(lo=jnp.asarray(lo), hi=jnp.asarray(hi), obj=jnp.arange(P) % O,
                      shown=jnp.asarray(sh), hollow_face=jnp.asarray(hf),
                      color=jnp.asarray(rng.uniform(0.2, 1.0, (P, 3)).astype(np.float32)),
                      tex=jnp.asarray(tx), tex_scale=jnp.full(P, 3.0, jnp.float32))


def cam(x=0.0, y=EYE, z=0.0, yaw=0.0, horizon=0.0):
    return Camera(pos=jnp.asarray([x, y, z], jnp.float32), yaw=jnp.float32(yaw),
                  horizon=jnp.float32(horizon))


def light():
    return (jnp.asarray([0.3, 0.8, 0.5], jnp.float32), jnp.ones(3, jnp.float32),
            jnp.float32(0.4), jnp.asarray(np.arange(O) % 100, jnp.int32))


B = 8   # every batch is padded to this size, so each renderer compiles once


def render_batch(fn, pairs):
    """Run a vmapped renderer over a list of (Primitives, Camera); returns numpy frames."""
    n = len(pairs)
    pairs = list(pairs) + [pairs[-1]] * (B - n)
    ps = jax.tree.map(lambda *x: jnp.stack(x), *[p for p, _ in pairs])
    cs = jax.tree.map(lambda *x: jnp.stack(x), *[c for _, c in pairs])
    ld, lt, amb, ot = light()
    rep = lambda x: jnp.broadcast_to(x, (B,) + x.shape)
    out = fn(ps, cs, rep(ld), rep(lt), rep(amb), rep(ot))
    return jax.tree.map(lambda x: np.asarray(x)[:n], out)


def pixels(lo, hi):
    """Pixel indices whose centres fall strictly inside the continuous range (lo, hi)."""
    return set(i for i in range(S) if lo < i + 0.5 < hi)


# a box straddling the optical axis: only its front face (z = 2) is visible from the origin
FRONT = ([-0.3, EYE - 0.3, 2.0], [0.4, EYE + 0.3, 2.5])


def test_box_at_known_pose_lands_on_predicted_pixels_with_predicted_depth():
    out = render_batch(fast, [(prims([FRONT]), cam())])
    ref = render_batch(reference, [(prims([FRONT]), cam())])
    cols = pixels(F * -0.3 / 2.0 + S / 2, F * 0.4 / 2.0 + S / 2)
    rows = pixels(F * -0.3 / 2.0 + S / 2, F * 0.3 / 2.0 + S / 2)   # y down: the top is y=+0.3
    want = np.zeros((S, S), bool)
    want[np.ix_(sorted(rows), sorted(cols))] = True
    for fr in (out, ref):
        np.testing.assert_array_equal(fr.instance[0] == 0, want)
        np.testing.assert_allclose(fr.depth[0][want], 2.0, rtol=1e-6)
        assert (fr.instance[0][~want] == -1).all() and (fr.depth[0][~want] == 0).all()
    # geometry's pinhole, which casts the renderer's rays, puts the corners where they show
    corners = jnp.asarray([[-0.3, EYE + 0.3, 2.0], [0.4, EYE - 0.3, 2.0]])
    c = geometry.camera_coords(corners - cam().pos, geometry.camera_axes(0.0, 0.0))
    np.testing.assert_allclose(np.asarray(geometry.to_pixels(c, S)),
                               [[F * -0.15 + S / 2, F * -0.15 + S / 2],
                                [F * 0.2 + S / 2, F * 0.15 + S / 2]], rtol=1e-5)
    np.testing.assert_allclose(np.asarray(c[:, 2]), [2.0, 2.0], rtol=1e-6)


def test_yaw_90_faces_plus_x_and_mirrors_correctly():
    # the FRONT box rotated to the +x side: x in [2, 2.5], z in [-0.3, 0.4]
    box = ([2.0, EYE - 0.3, -0.3], [2.5, EYE + 0.3, 0.4])
    out = render_batch(fast, [(prims([box]), cam(yaw=y)) for y in (0, 90, 180, 270)])
    seen = [(out.instance[i] == 0).sum() for i in range(4)]
    assert seen[0] == seen[2] == seen[3] == 0 and seen[1] > 0
    # facing +x the camera's right is world -z: z = 0.4 is at the left edge
    cols = pixels(F * -0.4 / 2.0 + S / 2, F * 0.3 / 2.0 + S / 2)
    hit_cols = set(np.nonzero((out.instance[1] == 0).any(0))[0].tolist())
    assert hit_cols == cols
    np.testing.assert_allclose(out.depth[1][out.instance[1] == 0], 2.0, rtol=1e-6)


def test_looking_down_moves_things_up_with_predicted_rows_and_depth():
    floor = ([-20, -0.1, -20], [20, 0.0, 20])
    hs = (0.0, 15.0, 30.0)
    out = render_batch(fast, [(prims([FRONT, floor]), cam(horizon=h)) for h in hs])
    tops = [np.nonzero(out.instance[i][:, S // 2] == 0)[0].min() for i in range(3)]
    assert tops[0] > tops[1] > tops[2]                  # the box climbs up the image
    floor_px = [(out.instance[i] == 1).sum() for i in range(3)]
    assert floor_px[0] < floor_px[1] < floor_px[2]      # and more floor comes into view
    h = math.radians(15.0)
    for y_up, z in ((0.3, 2.0), (-0.3, 2.0)):          # the front face's top and bottom edge
        zc = -y_up * math.sin(h) + z * math.cos(h)
        yd = -y_up * math.cos(h) - z * math.sin(h)
        v = F * yd / zc + S / 2
        inside = out.instance[1][int(v + 0.5 if y_up > 0 else v - 0.5), S // 2] == 0
        assert inside
    col = out.instance[1][:, S // 2] == 0
    rows = np.nonzero(col)[0]
    yn = (rows + 0.5 - S / 2) / F
    np.testing.assert_allclose(out.depth[1][rows, S // 2], 2.0 / (math.cos(h) - yn * math.sin(h)),
                               rtol=1e-5)


def test_hidden_boxes_and_boxes_containing_the_camera_are_not_drawn():
    around = ([-1, EYE - 1, -1], [1, EYE + 1, 1])
    out = render_batch(fast, [(prims([FRONT], shown=[False]), cam()),
                              (prims([FRONT, around]), cam())])
    assert (out.instance[0] == -1).all() and (out.semantic[0] == OTHER_CLASS).all()
    assert (out.rgb[0] == 0).all() and (out.depth[0] == 0).all()
    assert (out.instance[1] == 1).sum() == 0 and (out.instance[1] == 0).sum() > 0


def hollow_scene(cfg):
    sb = SceneBuilder("hollow_test", seed=0)
    sb.nav = {(0, 0)}
    cab = add_openable(sb, "Cabinet", [-0.4, 1.2, 1.5], [0.4, 1.9, 2.1], 4)
    apple = sb.add_block("Apple", [-0.1, 1.45, 1.7], [0.1, 1.7, 1.9])
    scene, _ = sb.build(cfg)
    st = initial_state(scene, (0.0, 0.0), 0, 0)
    return st.replace(obj_parent=st.obj_parent.at[apple].set(cab)), cab, apple


def state_views(states):
    return [(primitives(st), camera(st, CFG.camera_height)) for st in states]


def test_open_hollow_face_shows_the_inside_and_closed_hides_it():
    st, cab, apple = hollow_scene(CFG)
    opened_st = st.replace(obj_open=st.obj_open.at[cab].set(True))
    ld, lt, amb, ot = light()
    ot = st.scene.obj_type
    views = state_views([st, opened_st])
    ps = jax.tree.map(lambda *x: jnp.stack(x), *([p for p, _ in views] * (B // 2)))
    cs = jax.tree.map(lambda *x: jnp.stack(x), *([c for _, c in views] * (B // 2)))
    rep = lambda x: jnp.broadcast_to(x, (B,) + x.shape)
    out = jax.tree.map(lambda x: np.asarray(x)[:2],
                       fast(ps, cs, rep(ld), rep(lt), rep(amb), rep(ot)))
    closed, opened = out.instance
    c = S // 2
    assert (closed == apple).sum() == 0 and closed[c, c] == cab
    np.testing.assert_allclose(out.depth[0][c, c], 1.5, rtol=1e-5)
    assert opened[c, c] == apple
    np.testing.assert_allclose(out.depth[1][c, c], 1.7, rtol=1e-5)
    # beside the apple, inside the opening: the cabinet's back wall, seen from inside
    u = c + int(0.25 / 2.1 * F)
    assert opened[c, u] == cab
    np.testing.assert_allclose(out.depth[1][c, u], 2.1, rtol=1e-5)
    cls = type_tables()["class_of"]
    assert out.semantic[1][c, c] == cls[TYPE_ID["Apple"]]
    assert out.semantic[1][c, u] == cls[TYPE_ID["Cabinet"]]


def random_views(seed, n=6, m=40):
    """Random boxes around the camera (in front, behind, straddling, containing it; some hollow)
    and random cameras at the four yaws and ALFRED's horizons."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        c = rng.uniform(-4, 4, (m, 3)) + np.array([0, EYE, 0])
        half = rng.uniform(0.05, 1.2, (m, 3))
        boxes = [(c[j] - half[j], c[j] + half[j]) for j in range(m)]
        boxes[0] = ([-0.5, EYE - 0.5, -0.5], [0.5, EYE + 0.5, 0.5])  # contains the camera
        boxes[1] = ([-3, EYE - 0.2, -0.1], [3, EYE + 0.2, 0.1])      # straddles the camera plane
        hollow = np.where(rng.random(m) < 0.3, rng.integers(0, 6, m), -1)
        shown = rng.random(m) < 0.9
        yaw = 90.0 * (i % 4)
        hor = float(rng.choice([-30, -15, 0, 15, 30, 45, 60]))
        out.append((prims(boxes, shown=shown, hollow=hollow), cam(yaw=yaw, horizon=hor)))
    return out


@pytest.mark.parametrize("fn", [fast, fast_small], ids=["default_chunks", "overflowing_chunks"])
def test_fast_path_equals_brute_force_on_random_scenes(fn):
    views = random_views(1, n=B)
    got, ref = render_batch(fn, views), render_batch(reference, views)
    got = got[0] if isinstance(got, tuple) else got
    assert (ref.instance >= 0).mean() > 0.5              # the scenes are not empty
    np.testing.assert_array_equal(got.instance, ref.instance)
    np.testing.assert_array_equal(got.semantic, ref.semantic)
    np.testing.assert_allclose(got.depth, ref.depth, rtol=2e-5, atol=1e-6)
    diff = np.abs(got.rgb.astype(int) - ref.rgb.astype(int)).max(-1)
    assert (diff > 2).mean() < 0.002


def test_overflowing_chunks_need_more_passes_and_stay_exact():
    views = random_views(2, n=B, m=60)
    frame, st = render_batch(fast_small, views)
    assert (st["frame_passes"] > 1).all() and (st["row_passes"] > st["frame_passes"]).all()
    np.testing.assert_array_equal(frame.instance, render_batch(reference, views).instance)


def test_jit_and_vmap_agree_with_single_calls_and_frames_are_deterministic():
    st, cab, _ = hollow_scene(CFG)
    states = [st, st.replace(obj_open=st.obj_open.at[cab].set(True), yaw=jnp.int32(90),
                             horizon=jnp.int32(30))]
    single = jax.jit(lambda s: R.render_state(s, CFG))
    ld, lt, amb, _ = light()
    views = state_views(states)
    ps = jax.tree.map(lambda *x: jnp.stack(x), *([p for p, _ in views] * (B // 2)))
    cs = jax.tree.map(lambda *x: jnp.stack(x), *([c for _, c in views] * (B // 2)))
    sc = st.scene
    rep = lambda x: jnp.broadcast_to(x, (B,) + x.shape)
    batch = jax.tree.map(np.asarray, fast(ps, cs, rep(sc.light_dir), rep(sc.light_tint),
                                          rep(sc.ambient), rep(sc.obj_type)))
    # unbatched lighting and types (in_axes None) give the same frames
    partly = jax.jit(jax.vmap(R.make_renderer(CFG), in_axes=(0, 0, None, None, None, None)))
    part = jax.tree.map(np.asarray, partly(ps, cs, sc.light_dir, sc.light_tint, sc.ambient,
                                           sc.obj_type))
    for name in ("rgb", "instance", "semantic", "depth"):
        np.testing.assert_array_equal(getattr(part, name), getattr(batch, name))
    for i, s in enumerate(states):
        one = jax.tree.map(np.asarray, single(s))
        again = jax.tree.map(np.asarray, single(s))
        for name in ("rgb", "instance", "semantic", "depth"):
            np.testing.assert_array_equal(getattr(one, name), getattr(batch, name)[i])
            np.testing.assert_array_equal(getattr(one, name), getattr(again, name))


def test_shapes_dtypes_and_textures():
    wall = ([-5, -2, 3.0], [5, 5, 3.2])
    views = [(prims([wall], tex=[k]), cam()) for k in range(NUM_TEXTURES)]
    out = render_batch(fast, views)
    assert out.rgb.shape == (NUM_TEXTURES, S, S, 3) and out.rgb.dtype == np.uint8
    assert out.instance.dtype == np.int32 and out.semantic.dtype == np.int32
    assert out.depth.dtype == np.float32 and out.depth.shape == (NUM_TEXTURES, S, S)
    looks = []
    for k in range(NUM_TEXTURES):       # every pattern varies over the face: not a flat colour
        colours = np.unique(out.rgb[k].reshape(-1, 3), axis=0)
        assert len(colours) >= 2, k
        looks.append(out.rgb[k].astype(float).std())
    assert len(set(np.round(looks, 3))) == NUM_TEXTURES   # and the patterns differ


def test_bad_input_raises_clear_errors():
    p = prims([FRONT])
    batched = jax.tree.map(lambda x: jnp.stack([x, x]), p)
    ld, lt, amb, ot = light()
    with pytest.raises(ValueError, match="Primitives.lo has shape"):
        R.make_renderer(CFG)(batched, cam(), ld, lt, amb, ot)
    with pytest.raises(ValueError, match="chunks must be >= 1"):
        R.make_renderer(CFG, row_chunk=0)


def test_viz_panel_palette_and_png(tmp_path):
    out = render_batch(fast, [(prims([FRONT]), cam())])
    frame = jax.tree.map(lambda x: x[0], out)
    panel = viz.frame_panel(frame)
    assert panel.shape == (S, 3 * S, 3) and panel.dtype == np.uint8
    np.testing.assert_array_equal(panel[:, :S], frame.rgb)
    pal = viz.semantic_palette()
    assert pal.shape == (len(CLASSES), 3) and len(np.unique(pal, axis=0)) == len(CLASSES)
    assert (panel[:, 2 * S:][frame.depth == 0] == 0).all()
    path = str(tmp_path / "sub" / "panel.png")
    viz.save_png(path, panel)
    back = cv2.imread(path)[..., ::-1]
    np.testing.assert_array_equal(back, panel)
    with pytest.raises(ValueError, match="u8"):
        viz.save_png(path, panel.astype(np.float32))
    with pytest.raises(ValueError, match="one frame"):
        viz.frame_panel(out)

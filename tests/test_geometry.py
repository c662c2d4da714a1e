"""Camera geometry: conventions, the pixel a point lands in, pillars and the memory grid."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from escape_jax import geometry as G

SIZE, H_CAM = 300, 1.576          # ALFRED's camera height, written out: the test pins it


def pixel_of(point, pose, size=SIZE):
    proj = G.projection_matrix(*pose, size=size, camera_height=H_CAM)
    uv, valid = G.project(jnp.asarray(point, jnp.float32), proj, size)
    return np.asarray(uv) * size, bool(valid)


def test_intrinsics_60_degree_square():
    k = np.asarray(G.intrinsics(SIZE))
    assert k[0, 0] == pytest.approx(150.0 / math.tan(math.radians(30.0)), rel=1e-6)
    assert k[0, 2] == k[1, 2] == 150.0


def test_straight_ahead_is_image_centre_and_yaw_90_faces_plus_x():
    uv, ok = pixel_of([0.0, H_CAM, 3.0], (0.0, 0.0, 0.0, 0.0))
    assert ok and np.allclose(uv, [150.0, 150.0], atol=1e-3)
    uv, ok = pixel_of([3.0, H_CAM, 0.0], (0.0, 0.0, 90.0, 0.0))
    assert ok and np.allclose(uv, [150.0, 150.0], atol=1e-3)
    # facing +x, the camera's right is world -z: a point at z = -0.5 is right of centre
    uv, _ = pixel_of([2.0, H_CAM, -0.5], (0.0, 0.0, 90.0, 0.0))
    f = G.focal_length(SIZE)
    assert uv[0] == pytest.approx(150.0 + f * 0.5 / 2.0, abs=1e-3)
    assert math.floor(uv[0]) == 214 and math.floor(uv[1]) == 150


@pytest.mark.parametrize("xp", [np, jnp])
def test_camera_coords_and_pixels_follow_the_conventions(xp):
    """yaw 0 faces +z, 90 faces +x; positive horizon looks down; image rows grow downwards;
    the host (numpy, float64) and the jitted (jax, float32) paths agree."""
    def px(point, yaw, hor):
        c = G.camera_coords(xp.asarray(point) - xp.asarray([0.0, H_CAM, 0.0]),
                            G.camera_axes(yaw, hor, xp=xp), xp=xp)
        return np.asarray(G.to_pixels(c, 100, xp=xp)), float(c[2])

    (col, row), depth = px([0.0, H_CAM, 1.0], 0, 0)
    assert abs(col - 50) < 1e-5 and abs(row - 50) < 1e-5 and abs(depth - 1.0) < 1e-6
    (col, _), depth = px([1.0, H_CAM, 0.0], 90, 0)
    assert abs(col - 50) < 1e-5 and depth > 0
    assert px([0.3, H_CAM, 1.0], 0, 0)[0][0] > 50              # +x is to the right at yaw 0
    (_, row), _ = px([0.0, H_CAM - 0.5, 1.0], 0, 30)
    assert abs(row - 50) < 20                                 # looking down brings it up
    assert px([0.0, H_CAM - 0.5, 1.0], 0, 0)[0][1] > 50         # below the eye: lower half
    axes = G.camera_axes(np.array([0, 90])[:, None], np.array([0, 30, 60])[None, :], xp=xp)
    assert axes.shape == (2, 3, 3, 3)
    np.testing.assert_allclose(np.asarray(axes[1, 2]), np.asarray(G.camera_axes(90, 60)),
                               atol=1e-6)


def test_positive_horizon_looks_down():
    # a floor point 1.576 m ahead is 45 degrees down: centre at horizon 45, lower half at 0
    uv, ok = pixel_of([0.0, 0.0, H_CAM], (0.0, 0.0, 0.0, 45.0))
    assert ok and np.allclose(uv, [150.0, 150.0], atol=1e-3)
    uv, ok = pixel_of([0.0, 0.0, 5.0], (0.0, 0.0, 0.0, 0.0))
    assert ok and uv[1] > 150.0
    uv, ok = pixel_of([0.0, 2.5, 5.0], (0.0, 0.0, 0.0, 0.0))
    assert ok and uv[1] < 150.0


def test_pixel_centre_rays_round_trip():
    """The ray through pixel (i + .5, j + .5) projects back there (renderer's convention)."""
    pose = (1.25, -0.5, 270.0, 30.0)
    axes = np.asarray(G.camera_axes(pose[2], pose[3]))
    f = G.focal_length(SIZE)
    cam = np.array([pose[0], H_CAM, pose[1]])
    for i, j in [(0, 0), (299, 0), (17, 250), (150, 149)]:
        d_cam = np.array([(i + 0.5 - 150) / f, (j + 0.5 - 150) / f, 1.0])
        point = cam + 2.7 * d_cam @ axes
        uv, ok = pixel_of(point, pose)
        assert ok and np.allclose(uv, [i + 0.5, j + 0.5], atol=2e-3)


def test_the_memory_projection_lands_where_the_renderer_draws():
    """A small box's projected centre (projection_matrix + project, as the memory and the put
    rule use them) is a pixel of that box in the rendered frame, at any pose."""
    from escape_jax.config import SimConfig
    from escape_jax.sim import render
    from escape_jax.sim.state import Camera, Primitives

    cfg = SimConfig.tiny(resolution=64, max_boxes=8, max_objects=8)
    draw = jax.jit(render.make_renderer(cfg))
    rng = np.random.default_rng(0)
    hits = 0
    for yaw, hor in [(0, 30), (90, -30), (180, 60), (270, 0), (90, 45), (0, -15)]:
        eye = np.array([0.5, H_CAM, -0.25], np.float32)
        axes = np.asarray(G.camera_axes(yaw, hor))
        centre = eye + rng.uniform(1.0, 3.0) * (axes[2] + rng.uniform(-0.3, 0.3, 2) @ axes[:2])
        lo = np.zeros((8, 3), np.float32)
        lo[0] = centre - 0.05
        hi = lo + 0.1
        prims = Primitives(lo=jnp.asarray(lo), hi=jnp.asarray(hi), obj=jnp.arange(8),
                           shown=jnp.arange(8) == 0, hollow_face=jnp.full(8, -1),
                           color=jnp.ones((8, 3)), tex=jnp.zeros(8, jnp.int32),
                           tex_scale=jnp.ones(8))
        cam = Camera(pos=jnp.asarray(eye), yaw=jnp.float32(yaw), horizon=jnp.float32(hor))
        frame = draw(prims, cam, jnp.ones(3), jnp.ones(3), jnp.float32(0.5), jnp.zeros(8, jnp.int32))
        proj = G.projection_matrix(0.5, -0.25, yaw, hor, cfg.resolution, camera_height=H_CAM)
        uv, valid = G.project(jnp.asarray(centre, jnp.float32), proj, cfg.resolution)
        col, row = (np.asarray(uv) * cfg.resolution).astype(int)
        assert bool(valid) and int(frame.instance[row, col]) == 0, (yaw, hor)
        hits += 1
    assert hits == 6


def test_behind_camera_and_off_image_are_invalid_and_finite():
    proj = G.projection_matrix(0.0, 0.0, 0.0, 0.0, SIZE)
    pts = jnp.array([[0.0, H_CAM, -2.0], [0.0, H_CAM, 0.0], [5.0, H_CAM, 1.0], [0.1, 1.0, 2.0]])
    uv, valid = G.project(pts, proj, SIZE)
    assert valid.tolist() == [False, False, False, True]
    assert np.all(np.isfinite(np.asarray(uv)))


def test_grid_centred_on_start_and_pillars():
    cen = np.asarray(G.grid_centres(100, 0.25, (2.0, -1.0)))
    assert cen.shape == (100, 100, 2)
    assert np.allclose(cen[50, 50], [2.0, -1.0]) and np.allclose(cen[51, 50], [2.25, -1.0])
    assert np.allclose(cen[50, 52], [2.0, -0.5])
    h = np.asarray(G.pillar_heights(4, 0.0, 2.5))
    assert np.allclose(h, [0.3125, 0.9375, 1.5625, 2.1875])
    pts = np.asarray(G.pillar_points(8, 0.25, (0.0, 0.0), jnp.asarray(h)))
    assert pts.shape == (8, 8, 4, 3) and np.allclose(pts[4, 5, 2], [0.0, 1.5625, 0.25])
    ix = np.asarray(G.cell_index(jnp.array([2.25, -0.5]), 100, 0.25, (2.0, -1.0)))
    assert ix.tolist() == [51, 52]

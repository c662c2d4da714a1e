import numpy as np
import jax.numpy as jnp

from escape_jax import geometry
from escape_jax.alfred import sizes


def test_expert_poses_follow_the_moves():
    traj = {"scene": {"init_action": {"x": 1.0, "z": 2.0, "rotation": 90, "horizon": 30, "y": 0.9}},
            "plan": {"low_actions": [{"api_action": {"action": a}} for a in
                                     ("MoveAhead", "RotateLeft", "MoveAhead", "LookDown", "Stop")]}}
    poses = sizes.expert_poses(traj)
    assert poses[0] == (1.0, 2.0, 90, 30)
    assert poses[1] == (1.25, 2.0, 90, 30)            # yaw 90 faces +x
    assert poses[2] == (1.25, 2.0, 0, 30)             # rotate left: 90 -> 0, faces +z
    assert poses[3] == (1.25, 2.25, 0, 30)
    assert poses[4] == (1.25, 2.25, 0, 45)            # positive horizon looks down


def test_projection_of_a_box_ahead_is_centred():
    cam = jnp.array([0.0, 0.0, 0.0])
    lo, hi = jnp.array([-0.1, 1.476, 0.9]), jnp.array([0.1, 1.676, 1.1])
    box = np.asarray(sizes.project_box(lo, hi, cam, 0.0, 0.0))
    assert abs((box[0] + box[2]) / 2 - 150) < 1e-3 and abs((box[1] + box[3]) / 2 - 150) < 1.0
    f = geometry.focal_length(sizes.IMAGE)
    assert abs((box[2] - box[0]) - 2 * f * 0.1 / 0.9) < 1e-2   # near face at depth 0.9
    # looking down 30 degrees moves it up in the image
    up = np.asarray(sizes.project_box(lo, hi, cam, 0.0, 30.0))
    assert up[3] < box[1]


def _recorded(box):
    """The box ALFRED records for a projected extent: first and last pixel whose centre it covers."""
    box = np.asarray(box)
    return np.array([np.ceil(box[0] - 0.5), np.ceil(box[1] - 0.5),
                     np.floor(box[2] - 0.5), np.floor(box[3] - 0.5)], np.float32)


def test_a_recorded_box_ends_one_pixel_before_its_far_edges():
    rng = np.random.default_rng(1)
    gaps = []
    for _ in range(200):
        lo = jnp.asarray([rng.uniform(-0.5, 0.3), rng.uniform(1.2, 1.6), rng.uniform(0.8, 2.5)])
        hi = lo + jnp.asarray(rng.uniform(0.05, 0.3, 3))
        box = np.asarray(sizes.project_box(lo, hi, jnp.zeros(3), 0.0, 0.0))
        gaps.append(box - _recorded(box))
    gaps = np.array(gaps)
    # near edges: the first covered pixel starts within half a pixel; far edges: one pixel more
    np.testing.assert_allclose(gaps.mean(0), sizes.FAR_EDGES, atol=0.1)
    assert np.abs(gaps - sizes.FAR_EDGES).max() <= 0.5 + 1e-4


def test_fit_recovers_a_box_from_views():
    rng = np.random.default_rng(0)
    half, off = np.array([0.2, 0.1, 0.05]), np.array([0.0, 0.1, 0.0])
    pos = np.array([0.0, 0.8, 2.0], np.float32)
    samples = []
    for _ in range(12):
        cam = np.array([rng.uniform(-0.5, 0.5), 0.0, rng.uniform(0.6, 1.2)], np.float32)
        lo, hi = pos + off - half, pos + off + half
        bbox = _recorded(sizes.project_box(jnp.asarray(lo), jnp.asarray(hi), jnp.asarray(cam), 0.0, 45.0))
        samples.append(dict(key="k", pos=pos, rot=0.0, cam=cam, yaw=0.0, horizon=45.0, bbox=bbox))
    fit = sizes.fit_boxes(samples, ["k"], {"k": (np.full(3, 0.12, np.float32), np.zeros(3, np.float32))},
                          steps=400, prior_weight=0.01)
    h, o = fit["k"]
    np.testing.assert_allclose(h[:2], half[:2], atol=0.03)
    np.testing.assert_allclose(o[1], off[1], atol=0.03)


def test_box_iou():
    assert sizes.box_iou([0, 0, 9, 9], [0, 0, 9, 9]) == 1.0
    assert abs(sizes.box_iou([0, 0, 9, 9], [5, 0, 14, 9]) - 50 / 150) < 1e-9
    assert sizes.box_iou([0, 0, 1, 1], [5, 5, 6, 6]) == 0.0


def test_ids_and_pose_keys():
    assert sizes.id_type("Sink|+00.10|+00.90|-01.00|SinkBasin") == "SinkBasin"
    assert sizes.id_type("Apple|+00.10|+00.90|-01.00|AppleSliced_2") == "AppleSliced"
    assert sizes.pose_key("Mug", {"x": 2.55655, "y": 0.89476, "z": -3.0444}) == "Mug|+02.56|+00.89|-03.04"
    assert sizes.type_sizes()["Apple"]["frame"] == "local"

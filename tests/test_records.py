import numpy as np
import pytest

from escape_jax import categories as cat
from escape_jax.config import SimConfig
from escape_jax.records import TrajectoryDataset, read_record, record_trajectory, write_records
from escape_jax.sim.actions import Action
from escape_jax.sim.env import Env
from tests.sim.helpers import kitchen_state

CFG = SimConfig.tiny(resolution=32)


@pytest.fixture(scope="module")
def recorded():
    """(env, record, object slots) of a short toy trajectory, recorded once for the module."""
    env = Env(CFG)
    st, _, o = kitchen_state(xz=(0.75, 1.5), yaw=0, horizon=30)
    pick = (Action.PICKUP, cat.CLASS_ID["Apple"])
    steps = [(Action.MOVE, -1, *pick), (Action.MOVE, -1, *pick), (Action.PICKUP, o["apple"], *pick),
             (Action.ROT_R, -1, Action.PUT, cat.CLASS_ID["Fridge"])]
    return env, record_trajectory(env, st, steps, {"source": "toy"}, grid=24), o


def test_record_write_read_and_windows(tmp_path, recorded):
    env, rec, o = recorded
    assert rec.length == 4 and rec.success.tolist() == [True, True, True, True]
    assert rec.monitor[2, cat.CLASS_ID["Apple"]]               # in reach before the pickup
    write_records(tmp_path, [rec, rec])
    back = read_record(tmp_path / "000000.npz")
    np.testing.assert_array_equal(back.map_new, rec.map_new)
    ds = TrajectoryDataset(tmp_path)
    assert len(ds) == 2
    # re-rendering a recorded state reproduces the frame that was seen then
    st = back.state(3)
    assert int(st.held) == o["apple"]
    batch = next(ds.windows(length=3, batch=2, seed=0, cfg=CFG, grid=24))
    assert batch["rgb"].shape == (2, 3, 32, 32, 3) and batch["map_label"].shape == (2, 3, 24, 24, 87)
    assert batch["pose"].shape == (2, 3, 4)
    # cumulative: the map label never loses a non-floor entry along a window
    m = batch["map_label"][0].copy()
    m[..., cat.FLOOR_CLASS] = False
    assert (m[1] >= m[0]).all() and (m[2] >= m[1]).all()
    again = next(ds.windows(length=3, batch=2, seed=0, cfg=CFG, grid=24))
    np.testing.assert_array_equal(again["rgb"], batch["rgb"])


def test_corrupt_and_missing(tmp_path):
    with pytest.raises(FileNotFoundError, match="index.jsonl"):
        TrajectoryDataset(tmp_path)
    bad = tmp_path / "x.npz"
    bad.write_bytes(b"not a zip")
    with pytest.raises(ValueError, match="not a readable trajectory"):
        read_record(bad)


def test_a_record_written_before_shelves_reads_without_them(tmp_path, recorded):
    from escape_jax.sim.state import NO_SHELF

    _, rec, _ = recorded
    write_records(tmp_path, [rec])
    z = dict(np.load(tmp_path / "000000.npz"))
    del z["scene.shelf_y"]
    np.savez(tmp_path / "old.npz", **z)
    old = read_record(tmp_path / "old.npz")
    assert old.scene["shelf_y"].shape == rec.scene["shelf_y"].shape
    assert (old.scene["shelf_y"] == NO_SHELF).all()


def test_a_record_with_the_old_monitor_labels_is_refused(tmp_path, recorded):
    """Labels of the current subgoal's action (before 2026-12-15) mean something else: such a
    dataset must be re-collected, not trained on."""
    _, rec, _ = recorded
    write_records(tmp_path, [rec])
    z = dict(np.load(tmp_path / "000000.npz"))
    z["monitor"] = z.pop("manipulable")
    np.savez(tmp_path / "old.npz", **z)
    with pytest.raises(ValueError, match="old kind.*re-collect"):
        read_record(tmp_path / "old.npz")


def test_window_labels_count_from_the_window_start(tmp_path, recorded):
    from escape_jax.records import batched_renderer, window_labeller

    _, rec, _ = recorded
    write_records(tmp_path, [rec])
    ds = TrajectoryDataset(tmp_path)
    render, labeller = batched_renderer(CFG), window_labeller(CFG, 24)
    whole = ds.window_arrays([(ds[0], 0)], 5, 24, render)
    # from the first frame, the window's label is the recorded cumulative one
    from_start = ds.window_arrays([(ds[0], 0)], 5, 24, render, labeller)
    np.testing.assert_array_equal(from_start["map_label"], whole["map_label"])
    # a later window knows only what it saw itself: a subset of the cumulative label
    later = ds.window_arrays([(ds[0], 2)], 3, 24, render, labeller)["map_label"][0]
    cumulative = ds.window_arrays([(ds[0], 2)], 3, 24, render)["map_label"][0]
    assert later.shape == cumulative.shape == (3, 24, 24, 87)
    objects = lambda m: np.delete(m, cat.FLOOR_CLASS, -1)  # noqa: E731
    assert (objects(later) <= objects(cumulative)).all()
    assert objects(later).sum() < objects(cumulative).sum()
    assert objects(later[0]).sum() > 0


def test_head_keeps_the_first_frames_and_their_labels(tmp_path, recorded):
    _, rec, _ = recorded
    head = rec.head(3)
    assert head.length == 2 and head.dynamic["agent_xz"].shape[0] == 3
    for t in range(3):
        np.testing.assert_array_equal(head.map_label(t, 24), rec.map_label(t, 24))
    write_records(tmp_path, [head])
    assert TrajectoryDataset(tmp_path)[0].length == 2
    with pytest.raises(ValueError, match="no first 9"):
        rec.head(9)


def test_shifted_windows_move_poses_and_relift_the_label(tmp_path, recorded):
    """Moving the origin one cell along +x: poses lose a cell of x and the label's cell
    [ix, iz] is the unshifted one's [ix + 1, iz] (up to lifts that fall on a cell border)."""
    from escape_jax.records import batched_renderer, window_labeller

    _, rec, _ = recorded
    write_records(tmp_path, [rec])
    ds = TrajectoryDataset(tmp_path)
    render, labeller = batched_renderer(CFG), window_labeller(CFG, 24)
    base = ds.window_arrays([(ds[0], 0)], 4, 24, render, labeller)
    moved = ds.window_arrays([(ds[0], 0)], 4, 24, render, labeller,
                             shifts=np.array([[0.25, 0.0]], np.float32))
    np.testing.assert_allclose(moved["pose"][..., 0], base["pose"][..., 0] - 0.25, atol=1e-6)
    np.testing.assert_array_equal(moved["pose"][..., 1:], base["pose"][..., 1:])
    np.testing.assert_array_equal(moved["rgb"], base["rgb"])
    a, b = moved["map_label"][0, :, :-1], base["map_label"][0, :, 1:]
    assert b.sum() > 0 and (a != b).mean() < 1e-3
    with pytest.raises(ValueError, match="labeller"):
        ds.window_arrays([(ds[0], 0)], 4, 24, render, shifts=np.zeros((1, 2)))

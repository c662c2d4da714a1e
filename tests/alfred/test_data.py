"""Reading trajectories and layouts: bad files are one-line errors that name the file."""

import gzip
import re

import pytest

from escape_jax.alfred import data


def _traj(fp="FloorPlan1"):
    return '{"task_id": "t", "scene": {"floor_plan": "%s"}}\n' % fp


def test_a_jsonl_gz_is_read_line_by_line(tmp_path):
    f = tmp_path / "two.jsonl.gz"
    f.write_bytes(gzip.compress((_traj() + "\n" + _traj("FloorPlan2")).encode()))
    assert [t["scene"]["floor_plan"] for t in data.load_trajectories(data=f)] == [
        "FloorPlan1", "FloorPlan2"]
    assert len(data.load_trajectories(data=f, limit=1)) == 1


@pytest.mark.parametrize("content, says", [
    (b"hello\n", "not a gzip file"),
    (gzip.compress((_traj() * 400).encode(), mtime=0)[:-10], "cut short or damaged after line"),
    (gzip.compress(b"\xff\xfe\n", mtime=0), "not UTF-8 text at line 1"),
    (gzip.compress((_traj() + "{oops\n").encode(), mtime=0), ":2: not a JSON trajectory"),
    (gzip.compress(b"[1, 2]\n", mtime=0), "a trajectory without scene.floor_plan (not an object)"),
], ids=["not-gzip", "truncated", "not-utf8", "bad-line", "not-an-object"])
def test_a_bad_file_is_a_value_error_naming_it(tmp_path, content, says):
    f = tmp_path / "bad.jsonl.gz"
    f.write_bytes(content)
    with pytest.raises(ValueError, match=re.escape(says)) as e:
        data.load_trajectories(data=f)
    assert str(e.value).startswith(str(f)) and "\n" not in str(e.value)


def test_a_corrupt_layout_names_its_file(tmp_path):
    for key in ("layout", "objects", "openable"):
        (tmp_path / f"FloorPlan1-{key}.json").write_text("[]")
    (tmp_path / "FloorPlan1-objects.json").write_text('{"a": "\x01"}')
    with pytest.raises(ValueError, match=r"FloorPlan1-objects.json: not valid JSON \(Invalid "
                                         r"control character at, line 1 column 8\)"):
        data.load_layout("FloorPlan1", tmp_path)
    assert data.floor_plans(tmp_path) == ["FloorPlan1"]


def test_the_vendored_floor_plans_are_listed_by_number():
    names = data.floor_plans()
    assert names[:2] == ["FloorPlan1", "FloorPlan2"] and names[-1] == "FloorPlan430"
    assert set(data.DEV_UNSEEN_FLOOR_PLANS) <= set(names)

"""experiments/pair.py: two runs compared episode by episode, with the exact sign test."""

import json

import pytest

from tests import scripts


@pytest.fixture(scope="module")
def pair():
    return scripts.load("pair")


def _line(i, success, gc, actions):
    return {"id": f"ep{i}", "success": success, "goal_satisfied": gc, "goal_total": 2,
            "actions": actions, "steps": len(actions)}


def test_gained_and_lost_are_counted_on_the_shared_episodes(pair, tmp_path):
    a = [_line(0, True, 2, ["A"]), _line(1, False, 0, ["A", "B"]), _line(2, False, 1, ["C"]),
         _line(3, True, 2, ["D"])]
    b = [_line(0, True, 2, ["A"]), _line(1, True, 2, ["B"]), _line(2, True, 2, ["C", "C"]),
         _line(9, True, 2, ["E"])]                      # ep3 only in A, ep9 only in B
    (tmp_path / "a").mkdir()
    (tmp_path / "a" / "episodes.shard-0-of-2.jsonl").write_text(
        "".join(json.dumps(x) + "\n" for x in a[:2]))
    (tmp_path / "a" / "episodes.shard-1-of-2.jsonl").write_text(
        "".join(json.dumps(x) + "\n" for x in a[2:]))
    (tmp_path / "b.jsonl").write_text("".join(json.dumps(x) + "\n" for x in b))
    r = pair.compare(pair.lines(str(tmp_path / "a")), pair.lines(str(tmp_path / "b.jsonl")))
    assert (r["episodes"], r["same_actions"], r["success_a"], r["success_b"]) == (3, 1, 1, 3)
    assert (r["gained"], r["lost"], r["gained_ids"]) == (2, 0, ["ep1", "ep2"])
    assert r["gc_diff"] == pytest.approx((0 + 1 + 0.5) / 3)
    assert r["sign_p"] == 0.5


def test_the_sign_test_is_the_exact_two_sided_binomial(pair):
    assert pair.sign_test(6, 0) == pytest.approx(2 / 64)
    assert pair.sign_test(0, 0) == 1.0 and pair.sign_test(3, 3) == 1.0
    assert pair.sign_test(1, 9) == pytest.approx(2 * 11 / 1024)


def test_a_folder_without_lines_is_refused(pair, tmp_path):
    with pytest.raises(SystemExit, match="no episode lines"):
        pair.lines(str(tmp_path))


def test_floor_plans_are_counted_apart_and_tested_as_clusters(pair):
    def run(successes):
        return {f"ep{i}": {**_line(i, s, 2 * s, ["A"]), "floor_plan": f"FP{i % 3}"}
                for i, s in enumerate(successes)}

    a = run([True] * 6 + [False] * 3)
    b = run([False] * 6 + [True] * 3)          # FP0, FP1, FP2 each lose 2, gain 1
    r = pair.compare(a, b)
    assert list(r["floor_plans"]) == ["FP0", "FP1", "FP2"]
    assert all((q["episodes"], q["gained"], q["lost"]) == (3, 1, 2)
               for q in r["floor_plans"].values())
    # three houses all -1: only the two all-same-sign patterns of 8 reach |-3|
    assert r["floor_plan_p"] == pytest.approx(2 / 8)
    assert pair.sign_flip_test([0, 0]) == 1.0
    assert pair.sign_flip_test([-11, -7, 4]) == pytest.approx(4 / 8)   # 22, 14 and their negatives

"""experiments/tables.py: the maps-and-masks table comes from `escape eval perception` lines."""

import json
from pathlib import Path

import pytest

from tests import scripts


@pytest.fixture(scope="module")
def tables():
    return scripts.load("tables")


def _write(path: Path, lines):
    path.write_text("".join(json.dumps(x) + "\n" for x in lines))
    return path


def test_perception_rows_name_their_source_control_and_missing_metrics(tables, tmp_path):
    base = {"split": "dev_unseen", "n": 40, "frames": 32}
    film = _write(tmp_path / "film_cpu.dev.jsonl", [
        {**base, "name": "map_miou", "value": 0.25, "perception": "film"},
        {**base, "name": "depth_absrel", "value": 0.125, "perception": "film"}])
    black = _write(tmp_path / "shipped.black.jsonl", [
        {**base, "name": "map_miou", "value": 0.0002, "control": "black"}])
    rows = tables.load_perception([black, film])
    assert [(r["source"], r["checkpoint"], r["control"]) for r in rows] == [
        ("escape", "shipped", "black"), ("film", "film_cpu", "none")]
    table = tables.perception_table(rows)
    assert table[2].startswith("| dev_unseen | escape | shipped | black frames | 40 | 0.0002 |")
    assert "| film | film_cpu | real | 40 | 0.2500 | - | - | - | - | - | 0.125 | - |" in table[3]
    with pytest.raises(SystemExit, match="no eval perception lines"):
        tables.load_perception([_write(tmp_path / "empty.jsonl", [])])


def test_agent_rows_name_the_checkpoint_and_an_older_policy(tables, tmp_path):
    def summary(name, perception, **extra):
        return _write(tmp_path / f"{name}.json", [{
            "config": {"split": "dev_unseen", "instructions": "steps", "language": "parser",
                       "perception": perception, "aep": True}, **extra}])

    rows = tables.load([
        summary("oracle", "oracle", policy=tables.REVISION),           # no checkpoint, no tag
        summary("old_oracle", "oracle"),                               # the oracle too
        summary("expert", "expert"),                                   # no policy at all
        summary("now", "escape", checkpoint="lift", policy=tables.REVISION,
                monitor=tables.SHIPPED_MONITOR),                       # the shipped monitor
        summary("old", "escape", checkpoint="stage 9",                 # before the revision
                monitor=tables.SHIPPED_MONITOR),
        summary("dated", "film", checkpoint="film_cpu", policy="2026-01-01",
                monitor=tables.SHIPPED_MONITOR)])
    rows += tables.load([_write(tmp_path / "set.json", [{
        "config": {"split": "dev_unseen", "instructions": "steps", "language": "parser",
                   "perception": "escape", "aep": True,
                   "policy": {"target_threshold": 0.1, "sway_after": 2}},   # 2: the default
        "checkpoint": "lift", "policy": tables.REVISION, "monitor": tables.SHIPPED_MONITOR}])])
    assert rows[-1]["name"] == "escape (lift) [target_threshold=0.1]"
    mon = tables.load([_write(tmp_path / "mon.json", [{
        "config": {"split": "dev_unseen", "instructions": "steps", "language": "parser",
                   "perception": "escape", "aep": True, "monitor_dir": "runs/mon_b/export"},
        "checkpoint": "lift", "policy": tables.REVISION}])])
    assert mon[0]["name"] == "escape (lift) [monitor mon_b]"          # not the shipped monitor
    legacy = tables.load([_write(tmp_path / "legacy.json", [{     # before summaries named it
        "config": {"split": "dev_unseen", "instructions": "steps", "language": "parser",
                   "perception": "gt-masks", "aep": True}, "policy": tables.REVISION}])])
    assert legacy[0]["name"] == ("gt-masks" if tables.SHIPPED_MONITOR == tables.LEGACY_MONITOR
                                 else f"gt-masks [monitor {tables.LEGACY_MONITOR}]")
    rows = rows[:-1]
    assert sorted(r["name"] for r in rows) == [
        "escape (lift)", f"escape (stage 9) [policy before {tables.REVISION}]", "expert",
        "film (film_cpu) [policy of 2026-01-01]", "oracle",
        f"oracle [policy before {tables.REVISION}]"]


def test_runs_on_several_seeds_make_one_mean_and_std_line(tables, tmp_path):
    def summary(name, seed, sr, checkpoint="lift"):
        m = {"n": 20, "sr": sr, "gc": 2 * sr, "plwsr": sr / 2, "plwgc": sr}
        return _write(tmp_path / f"{name}.json", [{
            "config": {"split": "dev_unseen", "instructions": "steps", "language": "parser",
                       "perception": "escape", "aep": True, "seed": seed},
            "checkpoint": checkpoint, "policy": tables.REVISION, "metrics": {"all": m},
            "monitor": tables.SHIPPED_MONITOR}])

    rows = tables.load([summary("a", 0, 0.1), summary("b", 1, 0.2), summary("c", 2, 0.3),
                        summary("lone", 0, 0.5, checkpoint="other")])
    assert "escape (lift) [seed 2]" in [r["name"] for r in rows]
    table = tables.seeds_table(rows)
    assert len(table) == 3            # header, rule, the one group with several seeds
    assert table[2] == ("| dev_unseen | steps | escape (lift) | parser | 20 | 0,1,2 | "
                        "0.200 ± 0.100 | 0.400 ± 0.200 | 0.100 ± 0.050 | 0.200 ± 0.100 |")
    assert tables.seeds_table(rows[-1:]) == []


def test_the_failure_table_gives_the_seen_part_of_not_found_where_recorded(tables):
    def row(seen):
        s = {"metrics": {"all": {"sr": 0.25}}, "failures": {"object not found": 0.5}}
        return {"name": "escape", "split": "dev_unseen", "instructions": "steps",
                "summary": {**s, **({} if seen is None else {"not_found_in_view": seen})}}

    table = tables.failure_table([row(0.375), row(None)])
    assert table[2].endswith("| 0.250 | 0.000 | 0.500 | 0.000 | 0.000 | 0.000 | 0.375 |")
    assert table[3].endswith("| 0.000 | 0.000 | - |") and table[0].count("|") == table[2].count("|")


def test_the_readme_shows_the_shipped_agent_of_today_on_the_most_episodes(tables, tmp_path):
    shipped = tables.SHIPPED_CHECKPOINTS["escape"]

    def summary(name, n, perception="escape", checkpoint=shipped, policy=tables.REVISION,
                **config):
        return _write(tmp_path / f"{name}.json", [{
            "config": {"split": "dev_unseen", "instructions": "steps", "language": "parser",
                       "perception": perception, "aep": True, **config},
            "checkpoint": checkpoint, "policy": policy, "monitor": tables.SHIPPED_MONITOR,
            "metrics": {"all": {"n": n}}}])

    rows = tables.load([summary("few", 20), summary("all", 620), summary("seed", 620, seed=1),
                        summary("other", 900, checkpoint="stage 9"),
                        summary("old", 900, policy="2000-01-01"),
                        summary("set", 900, policy={"reach": 1.5}),
                        summary("agree", 900, masks="agree"),
                        summary("cells", 900, mask_cells=True),
                        summary("evidence", 900, target_evidence=True),
                        summary("navmax", 900, nav_max=True),
                        summary("sq", 900, masks="static"),
                        summary("oracle", 40, perception="oracle", checkpoint=None),
                        summary("expert", 620, perception="expert", checkpoint=None, policy=None)])
    names = {r["name"] for r in rows}
    assert {f"escape ({shipped}) [masks agree]", f"escape ({shipped}) [mask cells]",
            f"escape ({shipped}) [target evidence]", f"escape ({shipped}) [nav max]",
            f"escape w/ SQ ({shipped})"} <= names
    top = tables.headline(rows)
    assert sorted((r["name"], r["summary"]["metrics"]["all"]["n"]) for r in top) == [
        (f"escape ({shipped})", 620), ("expert", 620), ("oracle", 40)]
    prows = [{"checkpoint": shipped.replace(" ", "_")}, {"checkpoint": "perception_cpu_old"}]
    assert tables.headline_perception(prows) == prows[:1]

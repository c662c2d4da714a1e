import gzip
import json

import pytest

from escape_jax.alfred import replay


def test_resolve_object_ids(kitchen):
    trajs, scene, info, cfg = kitchen
    from escape_jax.alfred import episode
    state, einfo = episode.setup_episode_info(scene, info, trajs[0], cfg)
    oid = next(o for o in einfo.object_ids if o.startswith("Tomato|") and o.count("|") == 3)
    i = replay.resolve_object(einfo, oid)
    assert einfo.object_ids[i] == oid
    # THOR rounds some positions one centimetre off
    parts = oid.split("|")
    x = float(parts[1]) + 0.01
    assert replay.resolve_object(einfo, "|".join([parts[0], f"{x:+06.2f}"] + parts[2:])) == i
    # slices beyond the reserved slots wrap round
    s1 = replay.resolve_object(einfo, oid + "|TomatoSliced_1")
    s4 = replay.resolve_object(einfo, oid + "|TomatoSliced_4")
    assert s1 == s4 and einfo.types[s1] == "TomatoSliced"
    with pytest.raises(KeyError, match="Blender"):
        replay.resolve_object(einfo, "Blender|+00.00|+00.00|+00.00")


def test_expert_replays_succeed(bedroom):
    """The three valid_seen trajectories of a bedroom (two look-at-in-light, one pick-two)
    replay to success, and the targets' boxes match the recorded ones."""
    trajs, scene, info, cfg = bedroom
    rep = replay.replay(trajs, cfg=cfg, split="valid_seen")
    m = rep["metrics"][0]
    assert m["name"] == "replay_success" and m["n"] == len(trajs) == 3
    assert m["value"] == 1.0, rep["failures"]
    ious = {x["action"]: x for x in rep["metrics"][1:]}
    assert {"PickupObject", "PutObject", "ToggleObjectOn"} <= set(ious)
    assert ious["PickupObject"]["value"] > 0.6 and ious["PutObject"]["value"] > 0.3
    json.dumps(rep)   # the report is JSON


def test_replay_rejects_other_resolutions(kitchen):
    trajs, scene, info, cfg = kitchen
    from escape_jax.config import with_overrides
    with pytest.raises(ValueError, match="300"):
        replay.replay(trajs, cfg=with_overrides(cfg, resolution=64))


def test_lines_name_the_data_file_that_was_replayed(tmp_path, bedroom):
    trajs, *_ = bedroom
    f = tmp_path / "mine.jsonl.gz"
    f.write_bytes(gzip.compress((json.dumps(trajs[0]) + "\n").encode()))
    rep = replay.run(split="valid_seen", data=f)
    assert {m["split"] for m in rep["metrics"]} == {str(f)}
    assert rep["metrics"][0]["n"] == 1

"""`escape evaluate`: episode lines, resume after a crash, shards and merge, metrics, errors."""

import gzip
import json
import shutil

import pytest

from escape_jax.cli import main as cli
from escape_jax.agent.policy import PolicyConfig
from escape_jax.eval import episodes as E
from escape_jax.eval import evaluate as ev

TRAJECTORIES = (72, 84)        # two short valid_seen tasks (7 and 12 steps for the oracle)
FIELDS = {"id", "split", "task_id", "ann_index", "floor_plan", "task_type", "instructions",
          "language", "perception", "oracle", "gt_masks", "aep", "seed", "success",
          "goal_satisfied", "goal_total", "steps", "path_length_m", "expert_length",
          "expert_length_ours", "expert_success_ours", "parse_correct", "parse", "parse_error",
          "subgoals_done", "subgoals_total", "ended_by", "target_seen", "target_in_view",
          "target_in_view_steps", "target_best_prob", "nav_failures", "interaction_failures",
          "interactions_done", "interactions_other_class", "interaction_errors",
          "failed_interactions_other_class", "searches", "inspections", "found_inspecting",
          "trusted_plan_after", "near_checks_after", "failures", "seconds",
          "actions", "failure"}


@pytest.fixture(scope="module")
def full(tmp_path_factory):
    """(folder, config, lines) of a 4-episode oracle run on two short valid_seen tasks."""
    from escape_jax.alfred.data import load_trajectories

    root = tmp_path_factory.mktemp("evaluate")
    trajs = load_trajectories("valid_seen")
    data = root / "two.jsonl.gz"
    with gzip.open(data, "wt") as f:
        for i in TRAJECTORIES:
            f.write(json.dumps(trajs[i]) + "\n")
    cfg = ev.EvalConfig(data=str(data), episodes=4, perception="oracle", language="oracle")
    with pytest.MonkeyPatch.context() as mp:
        mp.chdir(root)                      # the expert-length cache goes under runs/cache
        assert ev.main(cfg, root / "full", batch=2, quiet=True) == 0
    return root, cfg, ev.read_lines(root / "full" / "episodes.jsonl")


def _same(a, b):
    key = lambda l: (l["id"], l["actions"], l["success"], l["steps"])  # noqa: E731
    assert sorted(map(key, a)) == sorted(map(key, b))


def test_every_episode_has_a_line_with_every_field(full):
    root, cfg, lines = full
    assert len(lines) == 4
    for line in lines:
        assert set(line) == FIELDS
        assert line["oracle"] and line["split"] == "two.jsonl.gz" and line["expert_length"] > 0
        assert line["expert_length_ours"] > 0 and len(line["actions"]) == line["steps"] + (
            line["actions"].endswith("X"))
        # every failed interaction has its simulator error (the policy counts the same ones)
        assert sum(line["interaction_errors"].values()) == line["interaction_failures"]
        assert line["failed_interactions_other_class"] <= line["interaction_failures"]
        if line["success"]:        # it acted on its last target: that target was in view
            assert line["target_in_view"] and 0 < line["target_in_view_steps"] <= line["steps"]
            assert line["interactions_done"] >= 1                # with the true masks, on the
            assert line["interactions_other_class"] == 0         # classes it was asked for
    summary = json.loads((root / "full" / "summary.json").read_text())
    assert summary["episodes"] == 4 and set(summary["failures"]) == set(E.FAILURES)
    assert summary["interactions_other_class"] == 0.0           # the oracle's true masks
    assert summary["not_found_in_view"] == sum(
        l["failure"] == "object not found" and l["target_in_view"] for l in lines) / 4
    assert 0 <= summary["metrics"]["all"]["plwsr"] <= summary["metrics"]["all"]["sr"] + 1e-9
    assert summary["checkpoint"] is None                 # the oracle reads no checkpoint
    from escape_jax.eval.evaluate import checkpoint_name, folder_identity
    from escape_jax.train.checkpoint import SHIPPED, read_meta
    shipped = read_meta(SHIPPED / "perception_cpu")
    assert checkpoint_name(ev.EvalConfig(perception="escape")) == shipped.get(
        "name", "perception_cpu")
    assert checkpoint_name(ev.EvalConfig(perception="film")) == read_meta(
        SHIPPED / "film_cpu").get("name", "film_cpu")
    assert folder_identity(cfg)["monitor"] is None       # nor a monitor
    assert folder_identity(ev.EvalConfig(perception="escape"))["monitor"] == read_meta(
        SHIPPED / "monitor_cpu").get("name", "monitor_cpu")


def test_a_crashed_run_resumes_to_the_same_lines(full, monkeypatch):
    root, cfg, lines = full
    out = root / "resumed"
    out.mkdir()
    shutil.copy(root / "full" / "config.json", out / "config.json")
    text = (root / "full" / "episodes.jsonl").read_text().splitlines()
    (out / "episodes.jsonl").write_text(text[0] + "\n" + text[1][: len(text[1]) // 2])
    monkeypatch.chdir(root)
    assert ev.main(cfg, out, batch=2, resume=True, quiet=True) == 0
    _same(ev.read_lines(out / "episodes.jsonl"), lines)


def test_a_subset_reuses_the_lines_of_a_larger_run(full, monkeypatch):
    root, cfg, lines = full
    monkeypatch.chdir(root)
    monkeypatch.setattr(E, "run", lambda *a, **k: pytest.fail("nothing should be run"))
    sub = ev.EvalConfig(**{**cfg.__dict__, "episodes": 2})
    assert ev.main(sub, root / "sub", batch=2, quiet=True, reuse=root / "full") == 0
    got = ev.read_lines(root / "sub" / "episodes.jsonl")
    want_ids = [s.id for s in E.select(E.alfred_specs(cfg.split, cfg.data, None)[0], 2, (0, 1))]
    assert sorted(l["id"] for l in got) == sorted(want_ids)
    _same(got, [l for l in lines if l["id"] in want_ids])
    other = ev.EvalConfig(**{**sub.__dict__, "aep": False})
    with pytest.raises(ev.UserError, match="differs in aep"):
        ev.main(other, root / "sub2", batch=2, quiet=True, reuse=root / "full")


def test_shards_merge_to_the_whole_run(full, monkeypatch):
    root, cfg, lines = full
    monkeypatch.chdir(root)
    out = root / "sharded"
    for i in range(2):
        assert ev.main(cfg, out, batch=2, shard=(i, 2), quiet=True) == 0
    assert ev.merge(out) == 0
    _same(ev.read_lines(out / "episodes.jsonl"), lines)
    assert json.loads((out / "summary.json").read_text())["policy"] == ev.REVISION


def test_bad_input_is_one_line_and_writes_nothing(full, tmp_path, capsys, monkeypatch):
    root, cfg, _ = full
    monkeypatch.chdir(root)
    run = ["evaluate", "--perception", "oracle", "--language", "oracle", "--episodes", "4"]
    on_data = run + ["--data", cfg.data]
    cases = [(run + ["--split", "valid_unseen"], "unknown split"),
             (on_data + ["--shard", "2/2"], "shard 2/2"),
             (on_data + ["--shard", "x"], "--shard must be i/n"),
             (on_data + ["--perception-dir", str(tmp_path / "none")], "no such folder"),
             (on_data + ["--out", str(root / "full"), "--seed", "1"], "another configuration"),
             (on_data + ["--out", str(root / "full"), "--policy-set", "reach=1.5"],
              "differs in policy"),
             (on_data + ["--policy-set", "speed=2"], "unknown config key 'speed'"),
             (on_data + ["--policy-set", "aep=false"], "cannot set aep"),
             (on_data + ["--policy-set", "target_threshold=1.5"], "(0, 1)"),
             (on_data + ["--masks", "agree"], "rule for escape's own masks"),
             (on_data + ["--mask-cells"], "escape's predicted depth"),
             (on_data + ["--target-evidence"], "reads escape's memory"),
             (on_data + ["--nav-max"], "reads escape's memory"),
             (on_data + ["--policy-set", "inspect_limit=-1"], "inspect_limit"),
             (on_data + ["--out", str(root / "full")], "--resume")]
    for args, msg in cases:
        assert cli(args) == 2, args
        err = capsys.readouterr().err.strip()
        assert msg in err and len(err.splitlines()) == 1, err
    assert len(ev.read_lines(root / "full" / "episodes.jsonl")) == 4     # left intact
    old = root / "older"                 # the same configuration, an older policy revision
    old.mkdir()
    ident = json.loads((root / "full" / "config.json").read_text())
    assert ident["policy_revision"] == ev.REVISION and ident["checkpoint"] is None
    (old / "config.json").write_text(json.dumps({**ident, "policy_revision": "2000-01-01"}))
    assert cli(on_data + ["--out", str(old), "--resume"]) == 2
    assert "differs in policy_revision" in capsys.readouterr().err
    older = root / "before-masks"        # a folder older than a field was run with its default
    older.mkdir()
    (older / "config.json").write_text(json.dumps({k: v for k, v in ident.items()
                                                   if k != "masks"}))
    assert ev.read_identity(older) == ident
    assert cli(["evaluate", "merge", str(tmp_path)]) == 2
    assert "no config.json" in capsys.readouterr().err


def test_policy_overrides_reach_the_agent_and_name_the_folder():
    cfg = ev.EvalConfig(perception="oracle", policy={"target_threshold": 0.3, "reach": 1.5})
    pol = cfg.policy_config(100, 0.25)
    assert pol.target_threshold == 0.3 and pol.reach == 1.5 and pol.grid == 100
    assert cfg.default_out().name == "valid_seen-oracle-steps-parser-reach1.5-target_threshold0.3-s0"
    assert ev.EvalConfig().policy_config(80, 0.3125) == PolicyConfig(grid=80, cell=0.3125)
    assert ev.EvalConfig(masks="agree").default_out().name == \
        "valid_seen-escape-steps-parser-masksagree-s0"


def test_failure_categories_follow_the_paper():
    base = {"success": False, "parse_correct": True, "ended_by": "max_fails",
            "target_seen": True, "nav_failures": 6, "interaction_failures": 4}
    assert E.failure_category({**base, "success": True}) is None
    assert E.failure_category({**base, "parse_correct": False}) == "language error"
    assert E.failure_category({**base, "target_seen": False}) == "object not found"
    assert E.failure_category({**base, "ended_by": "give_up"}) == "object not found"
    assert E.failure_category(base) == "navigation collision"
    assert E.failure_category({**base, "nav_failures": 2}) == "interaction failure"
    assert E.failure_category({**base, "ended_by": "stop"}) == "interaction failure"


def test_selection_is_even_and_shards_partition_it():
    specs = list(range(10))
    assert E.select(specs, 5) == [0, 2, 4, 6, 8]
    parts = [E.select(specs, 5, (i, 2)) for i in range(2)]
    assert sorted(parts[0] + parts[1]) == E.select(specs, 5)
    assert E.episode_seed(0, "a") == E.episode_seed(0, "a") != E.episode_seed(1, "a")


def test_error_names_follow_the_simulator():
    from escape_jax.sim.actions import Error

    assert E.ERROR_NAMES == tuple(e.name.lower() for e in Error)

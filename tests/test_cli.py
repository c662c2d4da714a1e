import pytest

from escape_jax import cli


def test_help_lists_the_commands(capsys):
    with pytest.raises(SystemExit) as e:
        cli.main(["--help"])
    assert e.value.code == 0
    out = capsys.readouterr().out
    for cmd in ("sim", "alfred", "expert", "parse", "eval", "train"):
        assert cmd in out


def test_bad_input_is_a_clear_error_not_a_crash(capsys):
    assert cli.main(["sim", "render", "--scene", "Castle:1", "--out", "/tmp/x.png"]) == 2
    assert "unknown scene 'Castle:1'" in capsys.readouterr().err
    assert cli.main(["train", "perception", "--data", "d", "--workdir", "w",
                     "--set", "nonsense=3"]) == 2
    assert "unknown config key" in capsys.readouterr().err
    assert cli.main(["train", "parser", "--out", "/tmp/none", "--only", "goal_9"]) == 2
    assert "unknown parser(s) ['goal_9']" in capsys.readouterr().err


def test_only_user_errors_are_one_line_errors(monkeypatch, capsys):
    """A UserError is one line and exit 2; a KeyError, or a ValueError from a library, is a
    bug and keeps its traceback."""
    import numpy as np

    from escape_jax.errors import UserError

    def fail(exc):
        def fn(a):
            raise exc
        return fn

    monkeypatch.setattr(cli, "cmd_sim_render", fail(UserError("bad --x; give a number")))
    assert cli.main(["sim", "render"]) == 2
    assert capsys.readouterr().err == "escape: error: bad --x; give a number\n"
    monkeypatch.setattr(cli, "cmd_sim_render", fail(KeyError("slot")))
    with pytest.raises(KeyError):
        cli.main(["sim", "render"])
    monkeypatch.setattr(cli, "cmd_sim_render", lambda a: np.zeros(3).reshape(2))
    with pytest.raises(ValueError):
        cli.main(["sim", "render"])


def test_eval_perception_scores_40_trajectories_unless_told():
    from escape_jax.eval import PERCEPTION_TRAJECTORIES

    assert cli.build_parser().parse_args(["eval", "perception"]).limit == PERCEPTION_TRAJECTORIES == 40
    assert cli.build_parser().parse_args(["eval", "perception", "--limit", "3"]).limit == 3
    assert cli.build_parser().parse_args(["alfred", "replay"]).limit is None


def test_expert_style_options_parse():
    a = cli.build_parser().parse_args(["expert", "--instances", "nearest", "--near-weight", "0"])
    assert a.instances == "nearest" and a.near_weight == 0.0
    a = cli.build_parser().parse_args(["expert"])
    assert a.instances == "alfred" and a.near_weight is None      # planner.NEAR_WEIGHT
    assert cli.main(["train", "perception", "--data", "d", "--workdir", "w",
                     "--map-set", "pooling=max"]) == 2


def test_the_compile_cache_is_per_user_and_can_be_turned_off(monkeypatch, tmp_path):
    monkeypatch.delenv("ESCAPE_COMPILE_CACHE", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert cli.compile_cache_dir() == tmp_path / "escape_jax" / "jax"
    monkeypatch.delenv("XDG_CACHE_HOME")
    monkeypatch.setenv("HOME", str(tmp_path))
    assert cli.compile_cache_dir() == tmp_path / ".cache" / "escape_jax" / "jax"
    monkeypatch.setenv("ESCAPE_COMPILE_CACHE", str(tmp_path / "mine"))
    assert cli.compile_cache_dir() == tmp_path / "mine"
    for off in ("off", "0", "OFF"):
        monkeypatch.setenv("ESCAPE_COMPILE_CACHE", off)
        assert cli.compile_cache_dir() is None

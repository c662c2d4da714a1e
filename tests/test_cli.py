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


def test_overrides_are_typed():
    assert cli._overrides(["a=3", "b=0.5", "c=true", "d=cpu"]) == {"a": 3, "b": 0.5, "c": True,
                                                                 "d": "cpu"}
    with pytest.raises(ValueError, match="KEY=VALUE"):
        cli._overrides(["oops"])


def test_expert_style_options_parse():
    a = cli.build_parser().parse_args(["expert", "--instances", "nearest", "--near-weight", "0"])
    assert a.instances == "nearest" and a.near_weight == 0.0
    a = cli.build_parser().parse_args(["expert"])
    assert a.instances == "alfred" and a.near_weight is None      # planner.NEAR_WEIGHT
    assert cli.main(["train", "perception", "--data", "d", "--workdir", "w",
                     "--map-set", "pooling=max"]) == 2

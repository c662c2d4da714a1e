"""Config overrides: KEY=VALUE text is cast by the field's declared type, bad keys are named."""

import pytest

from escape_jax.config import SimConfig, parse_overrides, with_overrides
from escape_jax.errors import UserError
from escape_jax.language.train import TrainConfig
from escape_jax.train.config import PerceptionTrainConfig


def test_values_take_their_fields_types():
    got = parse_overrides(PerceptionTrainConfig, ["steps=3", "lr=1", "init=3", "dense_sampling=no"])
    assert got == {"steps": 3, "lr": 1.0, "init": "3", "dense_sampling": False}
    assert type(got["lr"]) is float and type(got["init"]) is str
    assert parse_overrides(TrainConfig, ["limit=none", "modes=goal, goal+steps", "seed=2"]) == {
        "limit": None, "modes": ("goal", "goal+steps"), "seed": 2}
    assert parse_overrides(TrainConfig, ["limit=7"]) == {"limit": 7}
    assert parse_overrides(SimConfig, None) == {}


@pytest.mark.parametrize("pair, says", [
    ("steps=0.5", "PerceptionTrainConfig.steps must be int, got '0.5'"),
    ("dense_sampling=maybe", "PerceptionTrainConfig.dense_sampling must be bool, got 'maybe'"),
    ("nonsense=3", "unknown config key 'nonsense' for PerceptionTrainConfig"),
    ("oops", "expected KEY=VALUE, got 'oops'"),
])
def test_bad_overrides_are_user_errors(pair, says):
    with pytest.raises(UserError, match=says.replace("(", r"\(")):
        parse_overrides(PerceptionTrainConfig, [pair])


def test_with_overrides_names_unknown_keys():
    assert with_overrides(SimConfig.tiny(), resolution=32).resolution == 32
    with pytest.raises(UserError, match=r"unknown config key\(s\) \['fov'\] for SimConfig"):
        with_overrides(SimConfig.tiny(), fov=1.0)

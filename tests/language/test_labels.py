"""Label spaces and the task-type constraints of the joint decoding."""

import jax.numpy as jnp
import numpy as np
import pytest

from escape_jax.language.labels import (FIELDS, LabelSpace, build_label_space,
                                        constrained_decode, field_values)

EXAMPLES = [
    field_values("look_at_obj_in_light", {"object_target": "Book", "parent_target": "",
                                          "toggle_target": "DeskLamp", "mrecep_target": "",
                                          "object_sliced": False}),
    field_values("pick_and_place_simple", {"object_target": "Apple", "parent_target": "Fridge",
                                           "object_sliced": True}),
    field_values("pick_and_place_simple", {"object_target": "Book", "parent_target": "Desk"}),
    field_values("pick_and_place_with_movable_recep", {"object_target": "Apple",
                                                       "parent_target": "Desk",
                                                       "mrecep_target": "Bowl"}),
]


def test_field_values_match_alfred_conventions():
    v = EXAMPLES[1]
    assert v == {"task_type": "pick_and_place_simple", "object_target": "Apple",
                 "parent_target": "Fridge", "mrecep_target": "", "toggle_target": "",
                 "object_sliced": "1"}


def test_decode_obeys_task_type_constraints():
    space = build_label_space(EXAMPLES)
    n = space.sizes()
    # Logits that prefer a parent and a movable receptacle, but the look task most.
    logp = {f: jnp.full((1, n[f]), -5.0) for f in FIELDS}
    logp["task_type"] = jnp.full((1, 7), -50.0).at[0, 2].set(0.0)  # look_at_obj_in_light
    logp["parent_target"] = logp["parent_target"].at[0, space.index("parent_target", "Desk")].set(0.0)
    logp["mrecep_target"] = logp["mrecep_target"].at[0, space.index("mrecep_target", "Bowl")].set(0.0)
    logp["object_target"] = logp["object_target"].at[0, space.index("object_target", "Book")].set(0.0)
    logp["object_sliced"] = logp["object_sliced"].at[0, 1].set(0.0)  # "sliced" preferred
    idx, score = constrained_decode(space, logp)
    got = {f: space.values[f][int(idx[f][0])] for f in FIELDS}
    assert got == {"task_type": "look_at_obj_in_light", "object_target": "Book",
                   "parent_target": "", "mrecep_target": "", "toggle_target": "DeskLamp",
                   "object_sliced": "0"}  # books are never sliced, looks have no parent
    assert float(score[0]) < 0


def test_json_roundtrip_and_errors():
    space = build_label_space(EXAMPLES)
    back = LabelSpace.from_json(space.to_json())
    assert back == space and np.array_equal(back.allowed["parent_target"],
                                            space.allowed["parent_target"])
    assert space.index("object_target", "Unicorn") == -1
    with pytest.raises(ValueError, match="no training labels"):
        build_label_space([])
    with pytest.raises(ValueError, match="missing"):
        LabelSpace.from_json({"values": {}})

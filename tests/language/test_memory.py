"""The goal memory: a prior only for goals seen in training, its file, and its effect on the
goal-only ensemble."""

import numpy as np
import pytest

from escape_jax.alfred.data import episodes, load_trajectories
from escape_jax.language import bundle as B
from escape_jax.language import memory
from escape_jax.language.labels import FIELDS, field_values
from escape_jax.language.tokenizer import Tokenizer


@pytest.fixture(scope="module")
def parts():
    base = B.load()  # the two-mode parser alone
    eps = episodes(load_trajectories("train", limit=60))
    return base, eps, memory.from_episodes(eps, base.tokenizer, base.space, base.max_len)


def ids_of(base, *goals):
    return base.encode(list(goals), [None] * len(goals))


def test_prior_only_where_a_training_goal_matches(parts):
    base, eps, mem = parts
    e = eps[0]
    variant = "  " + e.goal.upper().rstrip(".") + " !"  # case and punctuation carry no meaning
    ids = ids_of(base, e.goal, variant, "Put the zebra on the moon.")
    prior, hit = mem.prior(ids), mem.matches(ids) > 0
    assert hit.tolist() == [True, True, False]
    truth = base.space.encode(field_values(e.task_type, e.pddl_params))
    same = [x for x in eps if base.tokenizer.tokens(x.goal) == base.tokenizer.tokens(e.goal)]
    for f in FIELDS:
        assert np.array_equal(prior[f][0], prior[f][1])
        assert not prior[f][2].any()
        if len({base.space.encode(field_values(x.task_type, x.pddl_params))[f] for x in same}) == 1:
            assert int(np.argmax(prior[f][0])) == truth[f]
            assert prior[f][0].max() == pytest.approx(mem.weight * np.log(1 + mem.floor))


def test_file_round_trip_and_clear_errors(parts, tmp_path):
    base, eps, mem = parts
    assert memory.load(tmp_path, base.tokenizer, base.space) is None  # a parser without one
    mem.save(tmp_path)
    back = memory.load(tmp_path, base.tokenizer, base.space)
    ids = ids_of(base, *(e.goal for e in eps[:20]))
    (p1, h1), (p2, h2) = [(m.prior(ids), m.matches(ids) > 0) for m in (mem, back)]
    assert h1.all() and np.array_equal(h1, h2)
    assert all(np.array_equal(p1[f], p2[f]) for f in FIELDS)
    other = Tokenizer(base.tokenizer.vocab + ("zzzz",), base.tokenizer.counts + (1,))
    with pytest.raises(memory.MemoryFileError, match="another vocabulary"):
        memory.load(tmp_path, other, base.space)
    path = tmp_path / memory.MEMORY_FILE
    path.write_bytes(path.read_bytes()[:100])
    with pytest.raises(memory.MemoryFileError, match="unreadable"):
        memory.load(tmp_path, base.tokenizer, base.space)
    with pytest.raises(ValueError, match="weight"):
        memory.from_episodes(eps, base.tokenizer, base.space, base.max_len, weight=-1.0)


def test_ensemble_follows_remembered_labels_and_leaves_other_goals(parts):
    base, eps, _ = parts
    a = eps[0]
    b = next(e for e in eps if field_values(e.task_type, e.pddl_params)
             != field_values(a.task_type, a.pddl_params))
    lab = field_values(b.task_type, b.pddl_params)
    strong = memory.build([a.goal], [lab], base.tokenizer, base.space, base.max_len,
                          weight=100.0)
    goals = [a.goal, "Put a clean mug in the coffee maker."]
    with_mem, _ = B.Ensemble((base,), strong).predict(goals, [None, None])
    without, _ = B.Ensemble((base,)).predict(goals, [None, None])
    assert with_mem[0] == lab  # the remembered goal takes its training labels
    assert with_mem[1] == without[1]  # a goal never seen is parsed as without the memory
    with pytest.raises(B.ParserFileError, match="another vocabulary"):
        other = Tokenizer(base.tokenizer.vocab + ("zzzz",), base.tokenizer.counts + (1,))
        B.Ensemble((base,), memory.build([a.goal], [lab], other, base.space, base.max_len))
    with pytest.raises(B.ParserFileError, match="max_len 64"):  # goals encoded another way
        B.Ensemble((base,), memory.build([a.goal], [lab], base.tokenizer, base.space, 64))


def test_the_shipped_goal_mode_remembers_the_train_goals():
    ens = B.shipped("goal")
    assert isinstance(ens, B.Ensemble) and ens.memory is not None
    rebuilt = memory.from_episodes(episodes(load_trajectories("train")), ens.tokenizer,
                                   ens.space, ens.max_len, weight=ens.memory.weight,
                                   floor=ens.memory.floor)
    assert rebuilt.table.keys() == ens.memory.table.keys()
    assert all(np.array_equal(rebuilt.table[k], ens.memory.table[k]) for k in rebuilt.table)
    assert (ens.memory.weight, ens.memory.floor) == (memory.WEIGHT, memory.FLOOR)

"""The expert solves each of ALFRED's 7 task types in procedural rooms, deterministically."""

import numpy as np
import pytest

from escape_jax import categories as cat
from escape_jax.config import SimConfig
from escape_jax.expert.planner import as_goal, solve
from escape_jax.expert.run import main, procedural_metrics, run_expert
from escape_jax.sim import procgen, taskgen
from escape_jax.sim.env import Env

CFG = SimConfig.tiny(resolution=96)


@pytest.fixture(scope="module")
def env():
    return Env(CFG)


@pytest.mark.parametrize("task_type", cat.TASK_TYPES)
def test_expert_solves_every_task_type(env, task_type):
    for room in taskgen.GOALS_VALID[task_type][:2]:
        state, info, spec = procgen.generate_episode(room, 5, CFG, task_type=task_type)
        res = solve(state, info, spec, env)
        assert res.success, (room, spec.goal, res.error, res.goal)
        assert res.goal[0] == res.goal[1] and res.failures == 0 and res.length > 0
        acts = [a for a, _ in res.actions]
        if task_type == "pick_heat_then_place_in_recep":
            assert "ToggleObjectOn" in acts and acts.count("OpenObject") >= 2
        if spec.object_sliced:
            assert "SliceObject" in acts
        # every interaction carried a non-empty true mask, navigation none
        for a, m in res.actions:
            assert (m is None) == (a in ("MoveAhead_25", "RotateLeft_90", "RotateRight_90",
                                         "LookUp_15", "LookDown_15"))
            assert m is None or m.any()


def test_expert_is_deterministic_and_accepts_task_pytrees(env):
    state, info, spec = procgen.generate_episode("Kitchen", 11, CFG)
    a = solve(state, info, spec, env)
    b = solve(state, info, spec.to_task(), env)
    assert as_goal(spec) == as_goal(spec.to_task())
    assert [x for x, _ in a.actions] == [x for x, _ in b.actions]
    for (_, ma), (_, mb) in zip(a.actions, b.actions):
        assert (ma is None and mb is None) or np.array_equal(ma, mb)
    r = run_expert(state, info, spec, env)
    assert r["success"] == a.success and r["length"] == a.length


def test_expert_reports_an_impossible_task(env):
    state, info, spec = procgen.generate_episode("LivingRoom", 0, CFG,
                                                 task_type="pick_and_place_simple")
    bad = taskgen.TaskSpec("pick_and_place_simple", "Apple", spec.parent_target)  # no apple here
    res = solve(state, info, bad, env)
    assert not res.success and "no candidate" in res.error


def test_procedural_metrics_lines(env):
    lines = procedural_metrics(2, CFG, seed0=3, env=env)
    assert [line["name"] for line in lines] == ["expert_procedural_solve_rate"]
    assert lines[0]["value"] == 1.0 and lines[0]["n"] == 2 and lines[0]["unit"] == "fraction"
    with pytest.raises(ValueError, match="another config"):
        procedural_metrics(1, SimConfig.tiny(resolution=64), env=env)
    with pytest.raises(ValueError, match="nothing to run"):
        main(limit=0, procedural=0)


def test_expert_puts_into_a_receptacle_inside_a_closed_cabinet(env):
    """Kitchen seed 234 (the first of 200-259 to do so) puts every movable receptacle of its
    task, a Pan, in a closed openable: the expert must open it to take one."""
    tb = cat.type_tables()
    state, info, spec = procgen.generate_episode(
        "Kitchen", 234, CFG, task_type="pick_and_place_with_movable_recep")
    pans = [i for i, t in enumerate(info.types) if t == spec.mrecep_target]
    parents = [info.types[info.extra["parent"][i]] for i in pans]
    assert spec.mrecep_target == "Pan" and pans and parents == ["Fridge"] * len(pans)
    assert all(tb["openable"][cat.TYPE_ID[p]] for p in parents)
    res = solve(state, info, spec, env)
    assert res.success, res.error
    acts = [a for a, _ in res.actions]
    assert acts.count("OpenObject") >= 2 and acts.count("CloseObject") >= 2

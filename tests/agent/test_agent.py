"""The oracle agent solves one episode of each task type; batched runs equal one at a time."""

import numpy as np
import pytest

from escape_jax import categories as cat
from escape_jax.agent import perception as P
from escape_jax.agent.agent import Agent
from escape_jax.config import SimConfig
from escape_jax.eval import episodes as E
from escape_jax.sim.env import Env
from escape_jax.sim.procgen import generate_episode
from escape_jax.sim.tasks import goal_conditions, visible_objects

CFG = SimConfig.tiny(resolution=64)
# one procedural episode per task type (room, seed), small enough for CI
EPISODES = {"pick_and_place_simple": ("Kitchen", 1), "pick_two_obj_and_place": ("Kitchen", 2),
            "look_at_obj_in_light": ("Bedroom", 0), "pick_clean_then_place_in_recep": ("Kitchen", 1),
            "pick_heat_then_place_in_recep": ("Kitchen", 2),
            "pick_cool_then_place_in_recep": ("Kitchen", 0),
            "pick_and_place_with_movable_recep": ("Kitchen", 1)}


def specs():
    out = []
    for tt, (room, seed) in EPISODES.items():
        spec = generate_episode(room, seed, CFG, task_type=tt)[2]
        out.append(E.EpisodeSpec(
            id=f"{room}:{seed}:{tt}", split="procedural", task_type=tt,
            pddl_params=spec.pddl_params, goal=spec.goal, task_id=f"{room}:{seed}:{tt}",
            floor_plan=room,
            start=lambda r=room, s=seed, t=tt: generate_episode(r, s, CFG, task_type=t)[0]))
    return out


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    oracle = P.load("oracle", CFG)
    video = tmp_path_factory.mktemp("video")
    out = {b: E.run(specs(), oracle, language="oracle", batch=b, sim_cfg=CFG,
                    video_dir=video if b == 1 else None) for b in (3, 1)}
    out["video"] = video
    return out


def test_the_oracle_agent_solves_every_task_type(runs):
    lines = runs[3]
    assert sorted(l["task_type"] for l in lines) == sorted(cat.TASK_TYPES)
    for l in lines:
        assert l["success"], l
        assert l["oracle"] and l["ended_by"] == "stop" and l["failure"] is None
        assert l["goal_satisfied"] == l["goal_total"] and l["subgoals_done"] == l["subgoals_total"]
        assert sum(l["interaction_errors"].values()) == l["interaction_failures"]


def test_a_batched_run_gives_each_episode_the_actions_of_a_run_alone(runs):
    alone = {l["id"]: l for l in runs[1]}
    for l in runs[3]:
        assert l["actions"] == alone[l["id"]]["actions"]
        assert (l["steps"], l["goal_satisfied"]) == (alone[l["id"]]["steps"],
                                                     alone[l["id"]]["goal_satisfied"])


def test_the_agent_alone_in_a_ten_line_loop():
    """The README's loop: the same episode solved by `Agent.act` with the Env directly."""
    tt = "pick_and_place_simple"
    state, _, spec = generate_episode(*EPISODES[tt], CFG, task_type=tt)
    env = Env(CFG)
    agent = Agent(P.load("oracle", CFG), seed=E.episode_seed(0, f"Kitchen:1:{tt}"))
    agent.reset(task_type=tt, pddl=spec.pddl_params)
    state, frame = env.reset(state)
    ok, actions = True, []
    while not bool(state.done):
        action, mask = agent.act(frame, ok, world=state)
        state, frame, info = env.step(state, frame, action, mask)
        ok = info.success
        actions.append(action)
    s, ts = goal_conditions(state, spec.to_task(), visible_objects(state, frame.instance, CFG))
    assert int(s) == int(ts) and actions[-1] == "Stop"


def test_the_oracle_source_needs_the_world_and_names_are_checked():
    with pytest.raises(ValueError, match="unknown perception"):
        P.load("lidar", CFG)
    src = P.load("oracle", CFG)
    agent = Agent(src)
    agent.reset(task_type="pick_and_place_simple",
                pddl={"object_target": "Apple", "parent_target": "Fridge"})
    frame = Env(CFG).render(generate_episode("Kitchen", 1, CFG)[0])
    with pytest.raises(ValueError, match="reads the world state"):
        agent.act(frame)
    assert np.asarray(frame.rgb).shape == (64, 64, 3)


def test_each_episode_gets_a_video_with_a_frame_per_action(runs):
    import cv2

    for line in runs[1]:
        cap = cv2.VideoCapture(str(runs["video"] / f"{E._safe(line['id'])}.mp4"))
        frames = 0
        while cap.read()[0]:
            frames += 1
        assert frames == len(line["actions"]) and frames > 0

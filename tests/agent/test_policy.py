"""The Adaptive Execution Policy on hand-made Views: scan, explore, approach, preempt, fall back."""

import numpy as np
import pytest

from escape_jax import categories as cat
from escape_jax.agent.perception import View
from escape_jax.agent.policy import Policy, PolicyConfig
from escape_jax.language.templates import Subgoal

G, S = 24, 60
APPLE, COUNTER, FLOOR = cat.CLASS_ID["Apple"], cat.CLASS_ID["CounterTop"], cat.FLOOR_CLASS


def view(policy, floor=None, target_cells=(), manip=(), mask=None, prob=1.0, depth=1.0):
    """A View holding what `policy` asked for: Apple cells (probability `prob`) in the
    target's map slot, everything `depth` metres away."""
    asked = policy.wants()
    nav = np.zeros((G, G), bool) if floor is None else floor
    top = np.where(nav, FLOOR, 255).astype(np.uint8)
    cmap = np.zeros((3, G, G), np.float32)
    masks = np.zeros((3, S, S), bool)
    for k, c in enumerate(asked):
        if c == APPLE:
            for cell in target_cells:
                cmap[k][cell] = prob
                top[cell] = APPLE
            if mask is not None:
                masks[k] = mask
    m = np.zeros(cat.NUM_CLASSES, np.float32)
    m[list(manip)] = 1.0
    return View(navigable=nav & (top == FLOOR), obstacle=(top != 255) & (top != FLOOR),
                top=top, class_map=cmap, masks=masks, manipulable=m,
                depth=np.full((S, S), depth, np.float16))


def room():
    floor = np.zeros((G, G), bool)
    floor[4:20, 4:20] = True
    return floor


def blob():
    m = np.zeros((S, S), bool)
    m[30:40, 25:35] = True
    return m


def policy(**kw):
    goals = [Subgoal("PickupObject", "Apple"), Subgoal("PutObject", "CounterTop")]
    return Policy(goals, PolicyConfig(grid=G, **kw), seed=0, task_type="pick_and_place_simple")


def steps(p, n, **view_kw):
    out = []
    for _ in range(n):
        p.observe(True)
        out.append(p.decide(view(p, **view_kw)))
    return out


def test_the_episode_starts_with_a_scan_then_walks_looking_down():
    p = policy()
    acts = [a for a, _ in steps(p, 6, floor=room())]
    assert acts[:4] == ["RotateRight_90"] * 4
    assert acts[4] == "LookDown_15" and acts[5] in ("MoveAhead_25", "RotateLeft_90",
                                                    "RotateRight_90")
    assert p.mode == "explore" and p.route_kind == "explore"


def test_exploration_goes_somewhere_new_and_each_destination_is_counted():
    p = policy()
    steps(p, 60, floor=room())
    assert p.stats["destinations"] >= 2
    assert p.nav.visited.sum() > 4                  # it walked
    assert p.k == 0 and not p.done


@pytest.mark.parametrize("aep", [True, False])
def test_the_monitor_preempts_exploration_only_with_aep(aep):
    p = policy(aep=aep)
    steps(p, 8, floor=room())                        # past the scan, walking
    p.observe(True)
    action, mask = p.decide(view(p, floor=room(), manip=[APPLE], mask=blob()))
    if aep:
        assert action == "PickupObject" and mask.sum() == 100
        assert p.acted_on == (APPLE, -1)             # what it meant: the subgoal's target
    else:
        assert action != "PickupObject" and mask is None


def test_a_mapped_target_is_approached_then_faced_and_acted_on():
    p = policy(aep=False)
    target = [(12, 18)]
    acts = []
    for _ in range(40):
        p.observe(True)
        a, m = p.decide(view(p, floor=room(), target_cells=target, mask=blob()))
        acts.append(a)
        if a == "PickupObject":
            break
    assert acts[-1] == "PickupObject"
    c = p._cell()
    assert np.hypot(c[0] - 12, c[1] - 18) <= 4      # within 1 m of the target cell
    p.observe(True)
    assert p.k == 1 and p.subgoal() == ("PutObject", "CounterTop")


def test_with_act_within_a_mask_too_far_away_is_not_acted_on():
    for depth, acts in ((3.0, False), (1.2, True)):
        p = policy(act_within=1.5)
        steps(p, 8, floor=room())
        p.observe(True)
        action, _ = p.decide(view(p, floor=room(), manip=[APPLE], mask=blob(), depth=depth))
        assert (action == "PickupObject") == acts, depth
    p = policy(act_within=1.5)
    steps(p, 8, floor=room())
    p.observe(True)
    with pytest.raises(ValueError, match="has none"):
        p.decide(view(p, floor=room(), manip=[APPLE], mask=blob(), depth=np.nan))
    with pytest.raises(ValueError, match="act_within"):
        PolicyConfig(act_within=-1.0)


def test_a_failed_interaction_is_not_retried_from_the_same_cell():
    p = policy()
    steps(p, 8, floor=room())
    p.observe(True)
    assert p.decide(view(p, floor=room(), manip=[APPLE], mask=blob()))[0] == "PickupObject"
    p.observe(False)
    assert p.stats["interaction_failures"] == 1 and p.k == 0
    a, _ = p.decide(view(p, floor=room(), manip=[APPLE], mask=blob()))
    assert a != "PickupObject"                        # this cell is a bad stand now


def test_an_open_that_keeps_failing_is_skipped():
    goals = [Subgoal("OpenObject", "Fridge"), Subgoal("PutObject", "Fridge")]
    p = Policy(goals, PolicyConfig(grid=G), task_type="pick_cool_then_place_in_recep")
    fridge = cat.CLASS_ID["Fridge"]
    for attempt in range(2):
        steps(p, 6, floor=room())
        p.observe(True)
        asked = p.wants()
        v = view(p, floor=room())
        v.masks[asked.index(fridge)] = blob()
        v.manipulable[fridge] = 1.0
        p.bad_stands[:] = False                      # let it try again where it stands
        assert p.decide(v)[0] == "OpenObject"
        p.observe(False)
    assert p.k == 1 and p.stats["skipped"] == 1


def test_a_search_acts_on_the_receptacle_it_opens():
    p = policy()
    steps(p, 8, floor=room())
    fridge = cat.CLASS_ID["Fridge"]
    p.search, p.mode = {"cls": fridge, "cell": (12, 12), "stage": "open"}, "arrive"
    p.observe(True)
    asked = p.wants()
    v = view(p, floor=room())
    v.masks[asked.index(fridge)] = blob()
    assert p.decide(v)[0] == "OpenObject" and p.acted_on == (fridge,)


def test_all_subgoals_done_means_stop():
    p = policy()
    p.k = 2
    p.observe(True)
    assert p.decide(view(p, floor=room())) == ("Stop", None)
    assert p.done and p.ended_by == "stop"


def test_a_target_seen_once_stays_the_goal_when_the_map_forgets_it():
    """A learned map may show the target from one heading only: the agent keeps going to it."""
    p = policy(aep=False)
    steps(p, 5, floor=room())                        # the scan
    acts = []
    for _ in range(40):
        p.observe(True)
        shown = [(12, 18)] if p.pose.yaw == 0 and not acts else []    # seen once, then gone
        a, _ = p.decide(view(p, floor=room(), target_cells=shown, mask=blob()))
        acts.append(a)
        if a == "PickupObject":
            break
    assert acts[-1] == "PickupObject" and "MoveAhead_25" in acts


def flickering(p):
    """A View whose free floor depends on the heading: half the room is furniture facing
    north or south, the other half facing east or west (what no real map does)."""
    floor = room()
    if p.pose.yaw % 180 == 0:
        floor[:, 12:] = False
    else:
        floor[:, :12] = False
    v = view(p, floor=floor)
    wall = room() & ~floor
    return v.replace(obstacle=wall, top=np.where(wall, COUNTER, v.top).astype(np.uint8))


def test_a_map_that_changes_its_mind_makes_the_agent_trust_its_plan():
    p = policy()
    moved = 0
    for _ in range(120):
        p.observe(True)
        a, _ = p.decide(flickering(p))
        moved += a == "MoveAhead_25"
    assert p.trust_plan and p.stats["trusted_after"] >= p.cfg.stuck_after
    assert moved >= 5 and p.nav.visited.sum() > 4
    # two routes dropped before a MoveAhead: routes are read on the map near the agent only,
    # and the dropped ones did not count as destinations (only routes that moved did)
    assert 0 < p.stats["near_checks_after"] <= p.stats["trusted_after"]
    assert p.stats["destinations"] <= moved


def test_a_steady_map_never_makes_the_agent_trust_its_plan():
    p = policy()
    steps(p, 120, floor=room())
    assert not p.trust_plan and "trusted_after" not in p.stats
    assert "near_checks_after" not in p.stats and p.dropped == 0


@pytest.mark.parametrize("threshold", [0.5, 0.2])
def test_a_faint_target_cell_is_a_target_only_under_a_lower_threshold(threshold):
    p = policy(aep=False, target_threshold=threshold)
    acts = [a for a, _ in steps(p, 40, floor=room(), target_cells=[(12, 18)], prob=0.3,
                                mask=blob())]
    assert ("PickupObject" in acts) == (threshold < 0.3)
    assert bool(p.seen[0]) == (threshold < 0.3)


def _with_counter(v, cells):
    """`v` with CounterTop mapped on `cells` (an obstacle, not navigable)."""
    for c in cells:
        v.top[c] = COUNTER
        v.navigable[c], v.obstacle[c] = False, True
    return v


def test_an_unseen_target_is_looked_for_where_alfred_finds_its_type():
    """An Apple is most often found on a counter top (priors.WHERE_FOUND): after a destination
    the agent stands by the mapped counter, faces it, and picks the apple there when the
    monitor says it is manipulable; its mask alone is not trusted; with inspect_limit 0 (the
    default) it only explores."""
    counter = [(12, 19), (13, 19)]
    for limit, monitor in ((0, True), (2, False), (2, True)):
        p = policy(inspect_limit=limit)
        acts, looked = [], 0
        for _ in range(150):
            p.observe(True)
            at_counter = p.search is not None and p.search["stage"] == "look" and p.mode == "arrive"
            looked += at_counter
            v = view(p, floor=room(), mask=blob() if at_counter else None,
                     manip=[APPLE] if at_counter and monitor else ())
            a, m = p.decide(_with_counter(v, counter))
            acts.append(a)
            if a == "PickupObject":
                break
        if limit == 0:
            assert "PickupObject" not in acts and p.stats["inspections"] == 0 and not looked
            continue
        assert p.stats["inspections"] >= 1 and looked and p.searched[12, 19]
        if not monitor:
            assert "PickupObject" not in acts and p.stats["found_inspecting"] == 0
            continue
        assert acts[-1] == "PickupObject" and p.stats["found_inspecting"] == 1
        assert p.stats["inspections"] == 1 and p.search is None
        c = p._cell()
        assert np.hypot(c[0] - 12, c[1] - 19) <= 4          # within 1 m of the counter


def test_an_inspection_that_shows_nothing_moves_on_to_the_next_cell_and_stops_at_its_limit():
    p = policy(aep=False, inspect_limit=2, inspect_after=0)
    counter = [(12, 19), (5, 19), (19, 12)]
    for _ in range(400):
        p.observe(True)
        p.decide(_with_counter(view(p, floor=room()), counter))
    assert p.stats["inspections"] == 2 and p.inspected == 2
    assert sum(bool(p.searched[c]) for c in counter) == 2     # two of the three looked at
    assert p.k == 0 and p.search is None and p.stats["destinations"] >= 2
    with pytest.raises(ValueError, match="inspect_limit"):
        PolicyConfig(inspect_limit=-1)

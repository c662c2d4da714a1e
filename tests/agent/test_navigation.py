"""The agent's navigable map, routes, frontier and facing on hand-made maps."""

import numpy as np

from escape_jax.agent.navigation import NavMap, disk, facing_yaw, frontier, turn_actions
from escape_jax.expert import nav as navlib


def test_navigable_is_floor_plus_stood_minus_bumped_and_the_blind_ring():
    m = NavMap(12, blind=1)
    floor = np.zeros((12, 12), bool)
    floor[2:10, 6] = True                          # a corridor the map shows
    known = floor.copy()
    known[5:8, 5:8] = True                         # around the agent: known, not floor
    m.stand((6, 6))
    m.bump((7, 6))
    nav = m.update(floor, known)
    assert nav[6, 6]                               # stood on
    assert not nav[7, 6]                           # bumped into
    assert nav[3, 6] and not nav[3, 5]
    assert not nav[5, 5]                           # known and not floor: not free
    m2 = NavMap(12, blind=1)
    m2.stand((6, 6))
    nav2 = m2.update(np.zeros((12, 12), bool), np.zeros((12, 12), bool))
    assert nav2.sum() == 5 and nav2[5, 6] and nav2[6, 7]   # the unknown cells 1 cell away


def test_route_reaches_the_nearest_goal_and_goes_stale_when_blocked():
    m = NavMap(10, blind=0)
    floor = np.zeros((10, 10), bool)
    floor[1:9, 1:9] = True
    floor[4, 1:8] = False                          # a wall with a gap at iz = 8
    m.update(floor, floor)
    goals = np.zeros((10, 10), bool)
    goals[6, 2] = True
    actions, goal = m.route((2, 2, 0), goals)
    assert goal[:2] == (6, 2)
    x, z, k = 2, 2, 0
    for a in actions:
        if a == navlib.MOVE:
            x, z = x + navlib.HEADING[k][0], z + navlib.HEADING[k][1]
            assert floor[x, z]
        else:
            k = (k + (3 if a == navlib.LEFT else 1)) % 4
    assert (x, z) == (6, 2)
    assert m.still_open((2, 2, 0), actions)
    floor[4, 8] = False                            # the gap closes, all else is mapped
    everything = np.ones_like(floor)
    m.update(floor, everything)
    assert not m.still_open((2, 2, 0), actions)
    first = [i for i, a in enumerate(actions) if a == navlib.MOVE][:2]
    assert m.still_open((2, 2, 0), actions, ahead=1)      # the gap is not the first move
    assert m.still_open((2, 2, 0), actions[:first[1]], ahead=None)
    m.bump((4, 8))                                        # a bump counts however far
    assert not m.still_open((2, 2, 0), actions, ahead=1)
    m.stand((4, 8))
    assert m.route((2, 2, 0), goals) is None
    m.update(floor, floor)                         # unmapped beyond the room: a way round
    assert m.route((2, 2, 0), goals) is not None


def test_frontier_disk_and_facing():
    nav = np.zeros((6, 6), bool)
    nav[1:4, 1:4] = True
    known = np.zeros((6, 6), bool)
    known[0:5, 0:4] = True
    f = frontier(nav, known)
    assert f[1:4, 3].all() and not f[2, 2]
    assert disk(7, (3, 3), 1).sum() == 5
    assert facing_yaw((5, 5), (5, 9)) == 0 and facing_yaw((5, 5), (9, 6)) == 90
    assert facing_yaw((5, 5), (1, 5)) == 270 and facing_yaw((5, 5), (5, 1)) == 180
    assert turn_actions(0, 270) == [navlib.LEFT] and turn_actions(90, 270) == [navlib.RIGHT] * 2

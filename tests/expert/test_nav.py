"""Grid BFS over poses: distances, reconstructed paths, blocked cells, bad starts."""

import numpy as np
import pytest

from escape_jax.expert import nav


def _walk(nav_grid, start, actions):
    x, z, r = start
    for a in actions:
        if a == nav.MOVE:
            dx, dz = nav.HEADING[r]
            assert nav_grid[x + dx, z + dz], "path walks into a blocked cell"
            x, z = x + dx, z + dz
        else:
            r = (r + (3 if a == nav.LEFT else 1)) % 4
    return x, z, r


def test_bfs_paths_are_shortest_and_avoid_walls():
    g = np.zeros((6, 6), bool)
    g[1:5, 1:5] = True
    g[2, 1:4] = False                      # a wall with a gap at z = 4
    dist, prev = nav.bfs(g, (1, 1, 0))
    goal = (3, 1, 2)                        # other side of the wall, facing -z
    path = nav.path_to(prev, goal)
    assert len(path) == dist[goal]
    assert _walk(g, (1, 1, 0), path) == goal
    # up 3, right 2 (one turn), down 3 (one turn): 8 moves + 2 turns
    assert dist[goal] == 10
    assert dist[2, 2, 0] == -1              # blocked cells are never reached
    assert nav.path_to(prev, (1, 1, 0)) == []


def test_turning_costs_and_look_actions():
    g = np.ones((3, 3), bool)
    dist, _ = nav.bfs(g, (1, 1, 0))
    assert dist[1, 1, 2] == 2 and dist[1, 1, 1] == 1 and dist[1, 1, 3] == 1
    assert nav.look_actions(30, 60) == ["LookDown_15"] * 2
    assert nav.look_actions(30, -15) == ["LookUp_15"] * 3


def test_bad_start_raises():
    with pytest.raises(ValueError, match="not navigable"):
        nav.bfs(np.zeros((3, 3), bool), (1, 1, 0))

"""Grid BFS over poses: distances equal a node-by-node search, paths, early stops, bad starts."""

from collections import deque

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


def _queue_bfs(g, start):
    """The textbook node-by-node BFS, as the reference distances."""
    dist = np.full(g.shape + (4,), -1, np.int32)
    dist[start] = 0
    todo = deque([start])
    while todo:
        x, z, k = todo.popleft()
        dx, dz = nav.HEADING[k]
        nxt = [(x, z, (k + 1) % 4), (x, z, (k + 3) % 4)]
        if 0 <= x + dx < g.shape[0] and 0 <= z + dz < g.shape[1] and g[x + dx, z + dz]:
            nxt.append((x + dx, z + dz, k))
        for n in nxt:
            if dist[n] < 0:
                dist[n] = dist[x, z, k] + 1
                todo.append(n)
    return dist


def test_bfs_paths_are_shortest_and_avoid_walls():
    g = np.zeros((6, 6), bool)
    g[1:5, 1:5] = True
    g[2, 1:4] = False                      # a wall with a gap at z = 4
    dist = nav.bfs(g, (1, 1, 0))
    goal = (3, 1, 2)                        # other side of the wall, facing -z
    path = nav.path_to(g, dist, goal)
    assert len(path) == dist[goal]
    assert _walk(g, (1, 1, 0), path) == goal
    # up 3, right 2 (one turn), down 3 (one turn): 8 moves + 2 turns
    assert dist[goal] == 10
    assert dist[2, 2, 0] == -1              # blocked cells are never reached
    assert nav.path_to(g, dist, (1, 1, 0)) == []


@pytest.mark.parametrize("seed", range(5))
def test_wavefront_equals_a_queue_search_on_random_grids(seed):
    rng = np.random.default_rng(seed)
    g = rng.random((23, 17)) < 0.7
    cells = np.argwhere(g)
    x, z = cells[rng.integers(len(cells))]
    start = (int(x), int(z), int(rng.integers(4)))
    dist = nav.bfs(g, start)
    np.testing.assert_array_equal(dist, _queue_bfs(g, start))
    for goal in np.argwhere(dist >= 0)[:: 37]:
        path = nav.path_to(g, dist, tuple(goal))
        assert len(path) == dist[tuple(goal)]
        assert _walk(g, start, path) == tuple(goal)


def test_goals_stop_the_search_at_the_nearest():
    g = np.ones((9, 9), bool)
    goals = np.zeros((9, 9), bool)
    goals[1, 7] = goals[7, 1] = True
    dist = nav.bfs(g, (1, 1, 1), goals)      # facing +x: (7, 1) is 6 moves ahead
    assert nav.nearest(dist, goals) == (7, 1, 1)
    assert dist[1, 7, 0] == -1               # 7 steps away: beyond the stopping level
    assert nav.nearest(dist, np.zeros((9, 9), bool)) is None


def test_turning_costs_and_look_actions():
    g = np.ones((3, 3), bool)
    dist = nav.bfs(g, (1, 1, 0))
    assert dist[1, 1, 2] == 2 and dist[1, 1, 1] == 1 and dist[1, 1, 3] == 1
    assert nav.look_actions(30, 60) == ["LookDown_15"] * 2
    assert nav.look_actions(30, -15) == ["LookUp_15"] * 3


def test_bad_start_raises():
    with pytest.raises(ValueError, match="not navigable"):
        nav.bfs(np.zeros((3, 3), bool), (1, 1, 0))

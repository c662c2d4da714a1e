"""Shortest action sequences between agent poses on the navigation grid (host-side BFS).

A node is (ix, iz, r): a navigable cell and the yaw index r = yaw / 90. Edges are ALFRED's
MoveAhead_25 (to the next navigable cell along the heading), RotateLeft_90 and RotateRight_90,
each costing one step; horizon changes are independent of position and added by the caller.
"""

from __future__ import annotations

from collections import deque

import numpy as np

HEADING = ((0, 1), (1, 0), (0, -1), (-1, 0))   # (dx, dz) for yaw 0, 90, 180, 270
MOVE, LEFT, RIGHT = "MoveAhead_25", "RotateLeft_90", "RotateRight_90"


def bfs(nav: np.ndarray, start: tuple[int, int, int]) -> tuple[np.ndarray, np.ndarray]:
    """(dist i32[G,G,4] with -1 unreachable, prev i32[G,G,4,2]: predecessor flat id, action)."""
    nav = np.asarray(nav, bool)
    g0, g1 = nav.shape
    ix, iz, r = start
    if not (0 <= ix < g0 and 0 <= iz < g1 and nav[ix, iz]):
        raise ValueError(f"start cell ({ix}, {iz}) is not navigable")
    dist = np.full((g0, g1, 4), -1, np.int32)
    prev = np.full((g0, g1, 4, 2), -1, np.int32)
    dist[ix, iz, r % 4] = 0
    todo = deque([(ix, iz, r % 4)])
    while todo:
        x, z, k = todo.popleft()
        d = dist[x, z, k] + 1
        dx, dz = HEADING[k]
        nxt = [((x, z, (k + 3) % 4), 1), ((x, z, (k + 1) % 4), 2)]
        mx, mz = x + dx, z + dz
        if 0 <= mx < g0 and 0 <= mz < g1 and nav[mx, mz]:
            nxt.insert(0, ((mx, mz, k), 0))
        for node, a in nxt:
            if dist[node] < 0:
                dist[node] = d
                prev[node] = ((x * g1 + z) * 4 + k, a)
                todo.append(node)
    return dist, prev


def path_to(prev: np.ndarray, goal: tuple[int, int, int]) -> list[str]:
    """The actions from the BFS start to `goal` (which must have been reached)."""
    names = (MOVE, LEFT, RIGHT)
    g1 = prev.shape[1]
    out = []
    node = tuple(goal)
    while prev[node][0] >= 0:
        p, a = prev[node]
        out.append(names[a])
        node = (p // 4 // g1, p // 4 % g1, p % 4)
    return out[::-1]


def look_actions(h_from: int, h_to: int) -> list[str]:
    """LookDown_15 / LookUp_15 steps between two horizons (multiples of 15)."""
    n = (h_to - h_from) // 15
    return ["LookDown_15"] * n if n > 0 else ["LookUp_15"] * (-n)

"""Shortest action sequences between agent poses on a navigation grid (the project's one BFS).

A node is (ix, iz, r): a navigable cell and the yaw index r = yaw / 90. Edges are ALFRED's
MoveAhead_25 (to the next navigable cell along the heading), RotateLeft_90 and RotateRight_90,
each costing one step; horizon changes are independent of position and added by the caller.

The search is a wavefront over whole arrays (NumPy), one array step per BFS level, so a
100 x 100 grid costs milliseconds rather than the ~0.1 s of a node-by-node queue: the expert
calls it once per subgoal, the agent every time its map changes under its route. Paths are
read back from the distances (`path_to`), preferring MoveAhead, then RotateLeft, then
RotateRight at each step back, so the same grid gives the same path.
"""

from __future__ import annotations

import numpy as np

HEADING = ((0, 1), (1, 0), (0, -1), (-1, 0))   # (dx, dz) for yaw 0, 90, 180, 270
MOVE, LEFT, RIGHT = "MoveAhead_25", "RotateLeft_90", "RotateRight_90"


def _shift(a: np.ndarray, dx: int, dz: int) -> np.ndarray:
    """out[x + dx, z + dz] = a[x, z]; what falls off the grid is dropped."""
    out = np.zeros_like(a)
    g0, g1 = a.shape
    xs, xd = (slice(0, g0 - dx), slice(dx, g0)) if dx >= 0 else (slice(-dx, g0), slice(0, g0 + dx))
    zs, zd = (slice(0, g1 - dz), slice(dz, g1)) if dz >= 0 else (slice(-dz, g1), slice(0, g1 + dz))
    out[xd, zd] = a[xs, zs]
    return out


def bfs(nav: np.ndarray, start: tuple[int, int, int], goals: np.ndarray | None = None
        ) -> np.ndarray:
    """i32[G0, G1, 4]: steps from `start` to every pose (-1: unreachable).

    With `goals` (bool[G0, G1] cells or bool[G0, G1, 4] poses) the search stops at the first
    level that reaches one: poses farther than that stay -1, which is all `nearest` needs.
    """
    nav = np.asarray(nav, bool)
    g0, g1 = nav.shape
    ix, iz, r = start
    if not (0 <= ix < g0 and 0 <= iz < g1 and nav[ix, iz]):
        raise ValueError(f"start cell ({ix}, {iz}) is not navigable")
    if goals is not None:
        goals = np.asarray(goals, bool)
        if goals.ndim == 2:
            goals = np.repeat(goals[:, :, None], 4, axis=2)
    dist = np.full((g0, g1, 4), -1, np.int32)
    front = np.zeros((g0, g1, 4), bool)
    front[ix, iz, r % 4] = True
    dist[front] = 0
    level = 0
    while front.any() and not (goals is not None and (front & goals).any()):
        level += 1
        nxt = np.roll(front, 1, axis=2) | np.roll(front, -1, axis=2)     # turn either way
        for k, (dx, dz) in enumerate(HEADING):
            nxt[:, :, k] |= _shift(front[:, :, k], dx, dz) & nav
        nxt &= dist < 0
        dist[nxt] = level
        front = nxt
    return dist


def nearest(dist: np.ndarray, goals: np.ndarray) -> tuple[int, int, int] | None:
    """The reached goal pose with the fewest steps (first in (ix, iz, r) order), or None."""
    goals = np.asarray(goals, bool)
    if goals.ndim == 2:
        goals = np.repeat(goals[:, :, None], 4, axis=2)
    d = np.where(goals & (dist >= 0), dist, np.iinfo(np.int32).max)
    flat = int(np.argmin(d))
    if d.flat[flat] == np.iinfo(np.int32).max:
        return None
    return tuple(int(v) for v in np.unravel_index(flat, d.shape))


def path_to(nav: np.ndarray, dist: np.ndarray, goal: tuple[int, int, int]) -> list[str]:
    """The actions from the BFS start to `goal`, which `dist` (from `bfs`) must have reached."""
    nav = np.asarray(nav, bool)
    x, z, k = (int(v) for v in goal)
    d = int(dist[x, z, k])
    if d < 0:
        raise ValueError(f"pose {goal} was not reached by the search")
    out = []
    while d > 0:
        dx, dz = HEADING[k]
        px, pz = x - dx, z - dz
        if (0 <= px < nav.shape[0] and 0 <= pz < nav.shape[1] and nav[px, pz]
                and dist[px, pz, k] == d - 1):
            out.append(MOVE)
            x, z = px, pz
        elif dist[x, z, (k + 1) % 4] == d - 1:       # turned left from heading k + 1
            out.append(LEFT)
            k = (k + 1) % 4
        elif dist[x, z, (k + 3) % 4] == d - 1:
            out.append(RIGHT)
            k = (k + 3) % 4
        else:
            raise ValueError(f"distances do not lead back from {goal} (not from bfs?)")
        d -= 1
    return out[::-1]


def look_actions(h_from: int, h_to: int) -> list[str]:
    """LookDown_15 / LookUp_15 steps between two horizons (multiples of 15)."""
    n = (h_to - h_from) // 15
    return ["LookDown_15"] * n if n > 0 else ["LookUp_15"] * (-n)

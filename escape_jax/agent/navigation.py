"""The agent's navigation on its own map: navigable cells, collision memory, routes, facing.

Everything is in the agent's start frame on the memory grid (G x G cells of `cell` metres,
cell (G//2, G//2) the start). A cell is navigable when the map says Floor and nothing else
there (paper 3.3), or the agent has stood on it; a cell where a MoveAhead failed is an
obstacle for the rest of the episode (FILM's and DISCO's collision memory). Routes are the
project's one BFS (`expert.nav`) over (cell, heading) poses.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from escape_jax.expert import nav as navlib


class NavMap:
    """Cells stood on and cells bumped into, combined with the map's own navigable cells."""

    def __init__(self, grid: int, blind: int = 4):
        self.grid = grid
        self.blind = blind
        self.visited = np.zeros((grid, grid), bool)
        self.blocked = np.zeros((grid, grid), bool)
        self.navigable = np.zeros((grid, grid), bool)
        self.safe = self.open = self.navigable

    def cell(self, ix: int, iz: int) -> tuple[int, int]:
        """Memory cell of a pose's (ix, iz) cell offsets from the start."""
        return ix + self.grid // 2, iz + self.grid // 2

    def inside(self, c) -> bool:
        return 0 <= c[0] < self.grid and 0 <= c[1] < self.grid

    def stand(self, c) -> None:
        if self.inside(c):
            self.visited[c] = True
            self.blocked[c] = False

    def bump(self, c) -> None:
        if self.inside(c):
            self.blocked[c] = True

    def update(self, map_navigable: np.ndarray, known: np.ndarray,
               obstacle: np.ndarray | None = None) -> np.ndarray:
        """bool[G, G]: what the agent may walk on now, given the map's navigable cells, the
        cells it knows anything about and its obstacle cells.

        Unknown cells within `blind` cells of a cell stood on count as free: the camera first
        sees the floor 0.42 m ahead looking 45 degrees down (0.91 m at 30), so the cells
        around the agent are never mapped, while what would block it there stands tall
        enough to be; walking looking down maps every cell before the agent enters it.
        Routes go through `safe` cells first, those not next to an obstacle (8-neighbours):
        a quarter of the floor cells a map shows are too close to furniture for ALFRED's
        agent to stand on (4% once obstacles are grown by a cell; measured on 5 train
        episodes with the oracle map), and every bump counts towards the 10 failures."""
        free = ~np.asarray(known, bool) & _grow(self.visited, self.blind)
        loose = np.asarray(map_navigable, bool) | free
        near = (_grow_square(np.asarray(obstacle, bool)) if obstacle is not None
                else np.zeros_like(loose))
        self.navigable = (loose | self.visited) & ~self.blocked
        self.safe = ((loose & ~near) | self.visited) & ~self.blocked
        self.open = (self.navigable | ~np.asarray(known, bool)) & ~self.blocked
        return self.navigable

    def route(self, start: tuple[int, int, int], goals: np.ndarray):
        """(actions, goal pose) of a shortest route to any of the navigable `goals` cells
        through safe cells (a goal itself may be next to an obstacle: one stands by the
        counter), else through any navigable ones, else through unmapped cells too (a map
        that shows no floor still lets the agent move, bumps teaching it); None if none."""
        ok = goals & self.navigable
        for nav, ok in ((self.safe | ok, ok), (self.navigable, ok), (self.open, goals & self.open)):
            if not ok.any():
                continue
            dist = navlib.bfs(nav, start, ok)
            goal = navlib.nearest(dist, ok)
            if goal is not None:
                return navlib.path_to(nav, dist, goal), goal
        return None

    def still_open(self, start: tuple[int, int, int], actions, bumps_only: bool = False,
                   ahead: int | None = None) -> bool:
        """Whether every MoveAhead of a planned route still lands on a cell that is not
        blocked nor mapped as anything but free floor (`bumps_only`: not blocked; `ahead`:
        the map is read for the first `ahead` MoveAheads only, bumps for all)."""
        x, z, k = start
        moves = 0
        for a in actions:
            if a == navlib.MOVE:
                dx, dz = navlib.HEADING[k]
                x, z = x + dx, z + dz
                near = not bumps_only and (ahead is None or moves < ahead)
                moves += 1
                if not (self.inside((x, z)) and (self.open if near else ~self.blocked)[x, z]):
                    return False
            elif a == navlib.LEFT:
                k = (k + 3) % 4
            elif a == navlib.RIGHT:
                k = (k + 1) % 4
        return True


def _grow(a: np.ndarray, r: int) -> np.ndarray:
    """a dilated by a disk of radius r cells."""
    k = (disk(2 * r + 1, (r, r), r)).astype(np.uint8)
    return cv2.dilate(a.astype(np.uint8), k).astype(bool)


def _grow_square(a: np.ndarray) -> np.ndarray:
    """a with its 8 neighbours set."""
    return cv2.dilate(a.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)


def disk(grid: int, centre, radius_cells: float) -> np.ndarray:
    """bool[G, G]: cells whose centre lies within `radius_cells` of `centre`'s."""
    ix, iz = np.meshgrid(np.arange(grid), np.arange(grid), indexing="ij")
    return (ix - centre[0]) ** 2 + (iz - centre[1]) ** 2 <= radius_cells ** 2 + 1e-9


def frontier(navigable: np.ndarray, known: np.ndarray) -> np.ndarray:
    """bool[G, G]: navigable cells next to a cell the map knows nothing about."""
    unknown = ~known
    near = np.zeros_like(unknown)
    near[1:] |= unknown[:-1]
    near[:-1] |= unknown[1:]
    near[:, 1:] |= unknown[:, :-1]
    near[:, :-1] |= unknown[:, 1:]
    return navigable & near


def facing_yaw(frm, to) -> int:
    """The yaw (multiple of 90) closest to the bearing from cell `frm` to cell `to`."""
    bearing = math.degrees(math.atan2(to[0] - frm[0], to[1] - frm[1]))   # 0 = +z, 90 = +x
    return int(round(bearing / 90.0)) % 4 * 90


def turn_actions(yaw_from: int, yaw_to: int) -> list[str]:
    """RotateLeft/RotateRight steps from one yaw to another (the shorter way; right on ties)."""
    d = (yaw_to - yaw_from) % 360
    return {0: [], 90: [navlib.RIGHT], 180: [navlib.RIGHT] * 2, 270: [navlib.LEFT]}[d]


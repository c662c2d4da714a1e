"""Are ALFRED's expert routes shortest? Walk each trajectory's navigation actions from its
`init_action` on our grid and compare every segment between two interactions with the BFS
distance between the same two poses (moves + rotations; looks are independent of position).

    python experiments/alfred_routes.py --split valid_seen --stride 6 --limit 40
"""

from __future__ import annotations

import argparse

import numpy as np

from escape_jax.expert import nav as navlib
from escape_jax.expert.run import alfred_episodes

TURN = {"RotateLeft": 3, "RotateRight": 1}


def segments(traj: dict, navg: np.ndarray, origin: np.ndarray, cell: float):
    """(ALFRED's steps, BFS steps) per navigation segment; None if the walk leaves the grid."""
    ia = traj["scene"]["init_action"]
    ix, iz = (int(round(v)) for v in (np.array([ia["x"], ia["z"]]) - origin) / cell)
    r = int(round(ia["rotation"] / 90)) % 4
    start, steps, out = (ix, iz, r), 0, []
    for low in traj["plan"]["low_actions"]:
        a = low["api_action"]["action"]
        if a == "MoveAhead":
            dx, dz = navlib.HEADING[r]
            ix, iz, steps = ix + dx, iz + dz, steps + 1
            if not (0 <= ix < navg.shape[0] and 0 <= iz < navg.shape[1] and navg[ix, iz]):
                return None
        elif a in TURN:
            r, steps = (r + TURN[a]) % 4, steps + 1
        elif not a.startswith("Look"):
            if steps:
                dist = navlib.bfs(navg, start)
                out.append((steps, int(dist[ix, iz, r])))
            start, steps = (ix, iz, r), 0
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--split", default="valid_seen")
    ap.add_argument("--stride", type=int, default=6)
    ap.add_argument("--limit", type=int, default=40)
    a = ap.parse_args()
    segs, skipped = [], 0
    for traj, state, _, _, cfg in alfred_episodes(split=a.split, stride=a.stride, limit=a.limit):
        sc = state.scene
        got = segments(traj, np.asarray(sc.nav), np.asarray(sc.grid_origin), cfg.cell)
        if got is None:
            skipped += 1
        else:
            segs += got
    ours = np.array(segs)
    print(f"{len(segs)} segments ({skipped} episodes left the grid): ALFRED {ours[:, 0].sum()} "
          f"steps, BFS {ours[:, 1].sum()}; longer than BFS: {int((ours[:, 0] > ours[:, 1]).sum())}")


if __name__ == "__main__":
    main()

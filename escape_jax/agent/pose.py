"""The agent's own pose: integrated from its actions and their success flags, never read.

The agent's frame is its start: it stands at (0, 0) facing +z (yaw 0) with ALFRED's start
horizon (30 degrees down in every ALFRED episode), and a step moves it one 0.25 m cell along
its heading. Positions are kept in whole cells, so dead reckoning is exact: a MoveAhead that
failed did not move it, a turn always turns, a look that failed did not tilt.

`start_frame_pose` maps a simulator state into the same frame (tests and oracle checks only:
the agent itself never calls it).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from escape_jax.expert.nav import HEADING

START_HORIZON = 30   # ALFRED's init_action horizon (all 6,631 train and valid_seen episodes)


@dataclasses.dataclass(frozen=True)
class Pose:
    """Cells (ix, iz) from the start along the start frame's x and z, yaw and horizon (deg)."""

    ix: int = 0
    iz: int = 0
    yaw: int = 0
    horizon: int = START_HORIZON

    @property
    def heading(self) -> int:
        """Yaw index 0..3 (0 faces +z, 1 faces +x)."""
        return (self.yaw // 90) % 4

    def ahead(self) -> tuple[int, int]:
        dx, dz = HEADING[self.heading]
        return self.ix + dx, self.iz + dz

    def after(self, action: str, ok: bool) -> "Pose":
        """The pose once `action` was taken and reported `ok` (success) or not."""
        if not ok:
            return self
        if action == "MoveAhead_25":
            ix, iz = self.ahead()
            return dataclasses.replace(self, ix=ix, iz=iz)
        if action == "RotateLeft_90":
            return dataclasses.replace(self, yaw=(self.yaw + 270) % 360)
        if action == "RotateRight_90":
            return dataclasses.replace(self, yaw=(self.yaw + 90) % 360)
        if action == "LookUp_15":
            return dataclasses.replace(self, horizon=self.horizon - 15)
        if action == "LookDown_15":
            return dataclasses.replace(self, horizon=self.horizon + 15)
        return self

    def array(self, cell: float) -> np.ndarray:
        """f32[4] (x, z, yaw, horizon) in metres and degrees: the mapping step's pose."""
        return np.array([self.ix * cell, self.iz * cell, self.yaw, self.horizon], np.float32)


def start_frame_pose(state, start_xz, start_yaw: int, cell: float) -> Pose:
    """A simulator state's pose in the frame of an agent that started at (start_xz, start_yaw):
    for checking dead reckoning against the truth."""
    d = (np.asarray(state.agent_xz, np.float64) - np.asarray(start_xz, np.float64)) / cell
    th = np.deg2rad(start_yaw)
    fwd = np.array([np.sin(th), np.cos(th)])
    right = np.array([np.cos(th), -np.sin(th)])
    return Pose(int(round(float(d @ right))), int(round(float(d @ fwd))),
                int(state.yaw - start_yaw) % 360, int(state.horizon))

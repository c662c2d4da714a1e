"""Dead reckoning: the agent's integrated pose equals the simulator's, in the start frame."""

import numpy as np

from escape_jax.agent.pose import Pose, start_frame_pose
from escape_jax.config import SimConfig
from escape_jax.sim.env import Env
from escape_jax.sim.toy import toy_state

ACTIONS = ("MoveAhead_25", "RotateLeft_90", "RotateRight_90", "LookUp_15", "LookDown_15")


def test_integrated_pose_equals_the_true_pose_over_random_actions():
    cfg = SimConfig.tiny()
    env = Env(cfg)
    rng = np.random.default_rng(3)
    for yaw in (0, 90, 180, 270):
        state, _, _ = toy_state(cfg, xz=(1.0, 0.5), yaw=yaw)
        start_xz, start_yaw = np.asarray(state.agent_xz), int(state.yaw)
        state, frame = env.reset(state)
        pose = Pose(horizon=int(state.horizon))
        moves = fails = 0
        for _ in range(60):
            a = ACTIONS[rng.choice(5, p=[0.5, 0.15, 0.15, 0.1, 0.1])]
            state, frame, info = env.step(state, frame, a)
            pose = pose.after(a, info.success)
            moves += a == ACTIONS[0] and info.success
            fails += not info.success
            assert pose == start_frame_pose(state, start_xz, start_yaw, cfg.cell)
        assert moves > 5 and fails > 0          # both kinds of step were exercised


def test_failed_actions_leave_the_pose_and_array_is_metric():
    p = Pose(ix=2, iz=-1, yaw=90, horizon=45)
    assert p.after("MoveAhead_25", False) == p
    assert p.after("MoveAhead_25", True) == Pose(3, -1, 90, 45)
    assert p.after("RotateLeft_90", True).yaw == 0
    assert p.after("LookUp_15", True).horizon == 30
    assert p.after("PickupObject", True) == p
    np.testing.assert_allclose(p.array(0.25), [0.5, -0.25, 90, 45])

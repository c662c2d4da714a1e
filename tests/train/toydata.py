"""A few short toy-kitchen trajectories recorded at the tiny presets' sizes (32 px, 16x16 grid)."""

from escape_jax import categories as cat
from escape_jax.config import SimConfig
from escape_jax.records import record_trajectory, write_records
from escape_jax.sim.actions import Action
from escape_jax.sim.env import Env
from tests.sim.helpers import kitchen_state

SIM = SimConfig.tiny(resolution=32)


def write_toy_dataset(root, n: int = 2):
    env = Env(SIM)
    pick = (Action.PICKUP, cat.CLASS_ID["Apple"])
    recs = []
    for i in range(n):
        st, _, o = kitchen_state(xz=(0.75 + 0.25 * i, 1.5), yaw=0, horizon=30)
        steps = [(Action.MOVE, -1, *pick), (Action.ROT_L, -1, *pick), (Action.ROT_R, -1, *pick),
                 (Action.MOVE, -1, *pick), (Action.PICKUP, o["apple"], *pick)]
        recs.append(record_trajectory(env, st, steps, {"source": "toy", "i": i}, grid=16))
    write_records(root, recs)
    return root

"""The agent's interaction horizons are what ALFRED's train plans say."""

from escape_jax.agent.priors import INTERACTION_HORIZON, interaction_horizon, interaction_horizons
from escape_jax.alfred.data import load_trajectories


def test_the_table_is_recomputed_from_the_vendored_train_split():
    assert interaction_horizons(load_trajectories("train")) == INTERACTION_HORIZON
    assert interaction_horizon("Fridge") == 60 and interaction_horizon("FloorLamp") == 0
    assert interaction_horizon("NoSuchType") == 45

"""The agent's priors (interaction horizons, where a type is found) are what ALFRED's train
plans say."""

from escape_jax.agent.priors import (INTERACTION_HORIZON, WHERE_FOUND, interaction_horizon,
                                     interaction_horizons, likely_places, where_found)
from escape_jax.alfred.data import load_trajectories


def test_the_tables_are_recomputed_from_the_vendored_train_split():
    trajs = list(load_trajectories("train"))
    assert interaction_horizons(trajs) == INTERACTION_HORIZON
    assert interaction_horizon("Fridge") == 60 and interaction_horizon("FloorLamp") == 0
    assert interaction_horizon("NoSuchType") == 45
    assert where_found(trajs) == WHERE_FOUND
    assert likely_places("Knife")[0] == ("CounterTop", 0.54)
    assert likely_places("Book")[0] == ("Bed", 0.48)
    assert likely_places("AppleSliced") == likely_places("Apple") != ()
    assert likely_places("NoSuchType") == ()
    assert all(share >= 0.05 and place != obj for obj, rows in WHERE_FOUND.items()
               for place, share in rows)

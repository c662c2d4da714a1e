import jax.numpy as jnp
import numpy as np

from escape_jax.model.monitor import egocentric_crop


def test_crop_puts_what_is_ahead_on_top():
    g = 9
    m = jnp.zeros((g, g, 1)).at[4, 6, 0].set(1.0)          # two cells along +z from (4, 4)
    crop = np.asarray(egocentric_crop(m, jnp.array([4, 4]), 0, 5))[..., 0]
    assert crop[0, 2] == 1.0 and crop.sum() == 1.0          # yaw 0 faces +z: straight ahead
    crop = np.asarray(egocentric_crop(m, jnp.array([4, 4]), 90, 5))[..., 0]
    assert crop[2, 0] == 1.0                                # facing +x, +z is on the left
    crop = np.asarray(egocentric_crop(m, jnp.array([0, 0]), 180, 5))[..., 0]
    assert crop.sum() == 0.0                                # off the map reads as zeros

"""The optimiser's parameter groups: frozen parameters never move, `fast` ones move at
`fast_scale` times the rate, and the readout group of the perception model is the lift
readout's gains and biases alone."""

import jax
import jax.numpy as jnp
import numpy as np
import optax
import pytest

from escape_jax import mapping
from escape_jax.model.config import MappingConfig
from escape_jax.train.config import PerceptionTrainConfig
from escape_jax.train.optim import make_optimizer
from escape_jax.train.perception import readout_params


def test_fast_group_moves_at_its_scale_and_frozen_group_not_at_all():
    params = {"a": jnp.ones(3), "b": jnp.ones(3), "c": jnp.ones(3)}
    grads = {"a": jnp.full(3, 0.1), "b": jnp.full(3, 0.1), "c": jnp.full(3, 0.1)}
    tx = make_optimizer(1e-2, steps=10, warmup=1, weight_decay=0.0, clip=1.0,
                        trainable=lambda p: {"a": True, "b": True, "c": False},
                        fast=lambda p: {"a": False, "b": True, "c": False}, fast_scale=10.0)
    state = tx.init(params)
    moved = params
    for _ in range(2):                      # step 0 of the warm-up has a rate of 0
        updates, state = tx.update(grads, state, moved)
        moved = optax.apply_updates(moved, updates)
    step = {k: float(params[k][0] - moved[k][0]) for k in params}
    assert step["a"] > 0 and step["c"] == 0.0
    np.testing.assert_allclose(step["b"], 10 * step["a"], rtol=1e-5)


def test_readout_group_is_the_lift_gains_and_biases():
    params = mapping.init_params(0, MappingConfig.tiny(depth_bins=8, class_embed=True, lift=True))
    picked = [jax.tree_util.keystr(k) for k, v in
              jax.tree_util.tree_flatten_with_path(readout_params(params))[0] if v]
    assert picked == ["['params']['lift_readout']['bias']", "['params']['lift_readout']['gain']"]


def test_readout_lr_scale_must_be_positive():
    with pytest.raises(ValueError, match="readout_lr_scale"):
        PerceptionTrainConfig.tiny(readout_lr_scale=0.0)

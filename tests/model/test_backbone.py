"""The ResNet backbone: GroupNorm sizes, stride 8/16/32 shapes by torch's padding rule, and
frames that do not depend on the rest of their batch."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from escape_jax.model.backbone import Backbone, ResNet, groups_for


def test_groups_keep_at_least_four_channels_each():
    assert [groups_for(c) for c in (2, 4, 8, 16, 64, 256, 512)] == [1, 1, 2, 4, 16, 32, 32]


@pytest.mark.parametrize("arch, expand", [("resnet18", 1), ("resnet50", 4)])
def test_levels_have_strides_8_16_32_and_ceil_shapes(arch, expand):
    x = jnp.zeros((1, 33, 33, 3))                       # ceil(33 / s): 5, 3, 2
    net = ResNet(arch, width=4)
    feats = net.apply(net.init(jax.random.key(0), x), x)
    assert [f.shape for f in feats] == [(1, 5, 5, 8 * expand), (1, 3, 3, 16 * expand),
                                        (1, 2, 2, 32 * expand)]


def test_a_frame_is_normalised_alone_and_levels_projected_to_c():
    net = Backbone("resnet18", width=8, channels=16)
    frames = jax.random.uniform(jax.random.key(1), (2, 32, 32, 3))
    params = net.init(jax.random.key(0), frames)
    fine, outs = jax.jit(net.apply)(params, frames)
    assert fine is None and [o.shape[-1] for o in outs] == [16, 16, 16]
    _, alone = net.apply(params, frames[1:])
    for a, b in zip(outs, alone):                       # no batch statistics couple frames
        np.testing.assert_allclose(np.asarray(a[1]), np.asarray(b[0]), atol=1e-5)
    assert not np.allclose(np.asarray(outs[0][0]), np.asarray(outs[0][1]))


def test_the_fine_level_is_stride_4_and_starts_at_zero():
    net = Backbone("resnet18", width=8, channels=16, fine=True)
    frames = jax.random.uniform(jax.random.key(1), (1, 33, 33, 3))
    params = net.init(jax.random.key(0), frames)
    fine, outs = net.apply(params, frames)
    assert fine.shape == (1, 9, 9, 16) and [o.shape[1] for o in outs] == [5, 3, 2]
    np.testing.assert_array_equal(np.asarray(fine), 0.0)       # adds nothing until trained
    coarse = Backbone("resnet18", width=8, channels=16)
    _, same = coarse.apply({"params": {k: v for k, v in params["params"].items()
                                       if not k.startswith("proj_fine")}}, frames)
    for a, b in zip(outs, same):                                # the coarse levels unchanged
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))

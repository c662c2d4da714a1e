"""AdamW with linear warm-up, a cosine schedule and global-norm clipping (the paper's optimiser)."""

from __future__ import annotations

import jax
import optax


def make_optimizer(lr: float, steps: int, warmup: int, weight_decay: float,
                   clip: float, trainable=None, fast=None,
                   fast_scale: float = 1.0) -> optax.GradientTransformation:
    """`trainable` (params -> pytree of bools) freezes the other parameters: no update and no
    weight decay (AdamW would otherwise shrink parameters that get no gradient). `fast`
    (params -> pytree of bools) picks parameters that learn at `fast_scale` times the rate: a
    new readout of a few numbers per class next to a pretrained network, which would
    otherwise take thousands of steps to move from its initialisation. The gradient is
    clipped over all parameters together, before the groups part."""
    def adamw(peak):
        schedule = optax.warmup_cosine_decay_schedule(
            init_value=0.0, peak_value=peak, warmup_steps=max(1, warmup),
            decay_steps=max(steps, warmup + 1), end_value=peak * 0.01)
        return optax.adamw(schedule, weight_decay=weight_decay)

    if trainable is None and (fast is None or fast_scale == 1.0):
        return optax.chain(optax.clip_by_global_norm(clip), adamw(lr))

    def labels(params):
        keep = trainable(params) if trainable else jax.tree.map(lambda _: True, params)
        quick = fast(params) if fast else jax.tree.map(lambda _: False, params)
        return jax.tree.map(lambda k, q: ("fast" if q else "train") if k else "frozen",
                            keep, quick)

    groups = {"train": adamw(lr), "fast": adamw(lr * fast_scale), "frozen": optax.set_to_zero()}
    return optax.chain(optax.clip_by_global_norm(clip), optax.multi_transform(groups, labels))

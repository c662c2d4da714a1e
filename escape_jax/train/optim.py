"""AdamW with linear warm-up, a cosine schedule and global-norm clipping (the paper's optimiser)."""

from __future__ import annotations

import jax
import optax


def make_optimizer(lr: float, steps: int, warmup: int, weight_decay: float,
                   clip: float, trainable=None) -> optax.GradientTransformation:
    """`trainable` (params -> pytree of bools) freezes the other parameters: no update and no
    weight decay (AdamW would otherwise shrink parameters that get no gradient)."""
    schedule = optax.warmup_cosine_decay_schedule(
        init_value=0.0, peak_value=lr, warmup_steps=max(1, warmup),
        decay_steps=max(steps, warmup + 1), end_value=lr * 0.01)
    tx = optax.chain(optax.clip_by_global_norm(clip),
                     optax.adamw(schedule, weight_decay=weight_decay))
    if trainable is None:
        return tx
    labels = lambda params: jax.tree.map(lambda t: "train" if t else "frozen",  # noqa: E731
                                         trainable(params))
    return optax.multi_transform({"train": tx, "frozen": optax.set_to_zero()}, labels)

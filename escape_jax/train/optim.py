"""AdamW with linear warm-up, a cosine schedule and global-norm clipping (the paper's optimiser)."""

from __future__ import annotations

import optax


def make_optimizer(lr: float, steps: int, warmup: int, weight_decay: float,
                   clip: float) -> optax.GradientTransformation:
    schedule = optax.warmup_cosine_decay_schedule(
        init_value=0.0, peak_value=lr, warmup_steps=max(1, warmup),
        decay_steps=max(steps, warmup + 1), end_value=lr * 0.01)
    return optax.chain(optax.clip_by_global_norm(clip),
                       optax.adamw(schedule, weight_decay=weight_decay))

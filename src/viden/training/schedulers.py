"""Learning-rate schedules (built by Hydra as partials: ``scheduler(optimizer, total_steps=...)``)."""

from __future__ import annotations

import math

from torch.optim import Optimizer
from torch.optim.lr_scheduler import LambdaLR


def warmup_cosine(optimizer: Optimizer, warmup_steps: int, total_steps: int, min_lr_ratio: float = 0.0) -> LambdaLR:
    """Linear warm-up from 0 to the base lr over ``warmup_steps``, then a cosine decay to ``min_lr_ratio``.

    Args:
        optimizer: the optimizer whose base lr is scaled.
        warmup_steps: optimizer steps of linear warm-up.
        total_steps: optimizer steps of the whole run (decay ends there; later steps stay at the minimum).
        min_lr_ratio: final lr as a fraction of the base lr.

    Returns:
        A per-step ``LambdaLR`` (its state dict holds no callables, so checkpoints stay ``weights_only``).
    """
    if warmup_steps < 0 or total_steps < 1:
        raise ValueError(f"warmup_cosine: need warmup_steps >= 0, total_steps >= 1; got {warmup_steps}, {total_steps}")
    warmup = min(warmup_steps, total_steps)

    def factor(step: int) -> float:
        if step < warmup:
            return (step + 1) / (warmup + 1)
        progress = min(1.0, (step - warmup) / max(1, total_steps - warmup))
        return min_lr_ratio + (1.0 - min_lr_ratio) * 0.5 * (1.0 + math.cos(math.pi * progress))

    return LambdaLR(optimizer, factor)

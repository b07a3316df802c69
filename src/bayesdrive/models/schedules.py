"""Per-step learning-rate schedules: built from the optimizer and the run's total optimiser steps."""

from __future__ import annotations

import math

import torch
from torch.optim.lr_scheduler import LambdaLR

from bayesdrive.errors import check


def warmup_cosine(
    optimizer: torch.optim.Optimizer, total_steps: int, warmup: float = 0.05, final: float = 0.02
) -> LambdaLR:
    """Linear warm-up over the first `warmup` fraction of the steps, then a cosine down to `final` x lr.

    The warm-up keeps Adam's first, poorly estimated steps small; the decay lets the last epochs settle
    instead of hopping between minibatch minima, which matters most on small, correlated driving logs.
    """
    check(0.0 <= warmup < 1.0, "model.scheduler.warmup", "in [0, 1)", warmup)
    check(0.0 <= final <= 1.0, "model.scheduler.final", "in [0, 1]", final)
    warm = max(1, round(warmup * total_steps))

    def factor(step: int) -> float:
        if step < warm:
            return (step + 1) / warm
        progress = min(1.0, (step - warm) / max(1, total_steps - warm))
        return final + (1.0 - final) * 0.5 * (1.0 + math.cos(math.pi * progress))

    return LambdaLR(optimizer, factor)

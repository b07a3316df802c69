"""Uncertainty-weighted shared control: u = (1 - s) u_net + s u_human, s = clip(kappa * Var, 0, 1)."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike


def human_share(var: ArrayLike, kappa: float) -> np.ndarray:
    """The human's share s of the command: grows with the network's predictive variance."""
    if kappa < 0:
        raise ValueError(f"control.kappa must be >= 0, got {kappa}")
    return np.clip(kappa * np.asarray(var, dtype=np.float64), 0.0, 1.0)


def blend(u_net: ArrayLike, u_human: ArrayLike, var: ArrayLike, kappa: float) -> np.ndarray:
    s = human_share(var, kappa)
    return (1.0 - s) * np.asarray(u_net, dtype=np.float64) + s * np.asarray(u_human, dtype=np.float64)

"""Uncertainty-weighted shared control: u = (1 - s) u_net + s u_human, s = clip(kappa * Var, 0, 1).

`human_share` is the paper's rule; `mode` picks a variant: `sigma` grows with the predictive standard
deviation instead of the variance, `smooth` saturates softly, s = 1 - exp(-kappa * Var), so small
variances already hand over a little and s never jumps to exactly 1. kappa = inf is the human-only
baseline (s = 1 everywhere), kappa = 0 the network-only one (s = 0).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from bayesdrive.errors import check

SHARE_MODES = ("variance", "sigma", "smooth")


def human_share(var: ArrayLike, kappa: float, mode: str = "variance") -> np.ndarray:
    """The human's share s of the command: grows with the network's predictive variance."""
    check(kappa >= 0, "control.kappa", ">= 0 (inf for human only)", kappa)
    check(mode in SHARE_MODES, "control.share", f"one of {', '.join(SHARE_MODES)}", mode)
    var = np.maximum(np.asarray(var, dtype=np.float64), 0.0)
    if math.isinf(kappa):
        return np.ones_like(var)
    if kappa == 0:
        return np.zeros_like(var)
    if mode == "sigma":
        return np.clip(kappa * np.sqrt(var), 0.0, 1.0)
    if mode == "smooth":
        return -np.expm1(-kappa * var)
    return np.clip(kappa * var, 0.0, 1.0)


@dataclass(frozen=True)
class ShareRule:
    """s from a variance in (1/m)^2: the variance is first expressed in `var_unit`, so kappa is unitless.

    `var_unit` has no default: the apps pass the square of the network's label scale (the RMS road
    curvature it was trained on), so Var = var_unit means the network is as unsure as the signal is
    large; a silent 1.0 would read kappa in m^2 instead.
    """

    kappa: float
    var_unit: float
    mode: str = "variance"

    def __post_init__(self) -> None:
        check(self.kappa >= 0, "control.kappa", ">= 0 (inf for human only)", self.kappa)
        check(self.mode in SHARE_MODES, "control.share", f"one of {', '.join(SHARE_MODES)}", self.mode)
        check(self.var_unit > 0, "control.var_unit", "> 0", self.var_unit)

    @property
    def policy(self) -> str:
        """network (kappa = 0), human (kappa = inf) or shared."""
        return "network" if self.kappa == 0 else "human" if math.isinf(self.kappa) else "shared"

    def share(self, var: ArrayLike) -> np.ndarray:
        return human_share(np.asarray(var, dtype=np.float64) / self.var_unit, self.kappa, self.mode)

    def blend(self, u_net: ArrayLike, u_human: ArrayLike, var: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """(u, s): the blended command and the human share used."""
        s = self.share(var)
        return (1.0 - s) * np.asarray(u_net, dtype=np.float64) + s * np.asarray(u_human, dtype=np.float64), s

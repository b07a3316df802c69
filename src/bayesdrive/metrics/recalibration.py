"""Post-hoc recalibration of the predictive distribution, fitted on the validation split only.

MC-dropout variance measures how much the sampled networks disagree, not how wrong the mean is; on a
small real log the two can differ by an order of magnitude. Four maps, each fitted once on validation
predictions and then applied unchanged to every split (and stored with the checkpoint):

- `none`: the raw MC variance (plus a fixed `mc.tau_inv`, if set);
- `tau`: Var + tau, tau minimising validation NLL (homoscedastic noise, Gal 2016);
- `scale`: c Var, c = mean((y - mu)^2 / Var), the NLL-optimal scale (closed form);
- `isotonic`: the Gaussian CDF composed with the validation PITs' empirical CDF (Kuleshov et al. 2018).
  It corrects quantiles, not variances: calibration and coverage use the recalibrated CDF; NLL and the
  z statistics, which need a Gaussian variance, are None for it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.optimize import minimize_scalar
from scipy.special import ndtr

from bayesdrive.errors import ConfigError
from bayesdrive.metrics.uncertainty import CALIBRATION_LEVELS, gaussian_nll, split_metrics
from bayesdrive.moments import Array

KINDS = ("none", "tau", "scale", "isotonic")  # the maps `mc.recalibration` names
GAUSSIAN_ONLY = ("nll", "z_abs", "z_sq")


def scaled_variance(var: Array, var_scale: float, tau_inv: float) -> Array:
    """var_scale * Var + tau: where the MC variance meets its fitted map (arrays, tensors, TorchScript)."""
    return var_scale * var + tau_inv


@dataclass(frozen=True)
class Recalibration:
    kind: str = "none"  # one of KINDS
    tau_inv: float = 0.0
    var_scale: float = 1.0
    # isotonic: increasing knots (PIT, calibrated PIT) from (0, 0) to (1, 1)
    knots: tuple[list[float], list[float]] | None = field(default=None, repr=False)

    def variance(self, var: np.ndarray) -> np.ndarray:
        return scaled_variance(np.asarray(var, dtype=np.float64), self.var_scale, self.tau_inv)

    def pit(self, target: np.ndarray, mean: np.ndarray, var: np.ndarray) -> np.ndarray:
        """Probability integral transform F(y) of each frame under the recalibrated predictive CDF."""
        p = ndtr((target - mean) / np.sqrt(self.variance(var)))
        return p if self.knots is None else np.interp(p, *self.knots)

    def metrics(self, target: np.ndarray, mean: np.ndarray, var: np.ndarray) -> dict[str, float | None]:
        target, mean = (np.asarray(a, dtype=np.float64) for a in (target, mean))
        out = split_metrics(target, mean, self.variance(var))
        if self.knots is None or out["calibration_error"] is None:
            return out
        p = self.pit(target, mean, var)
        levels = (np.arange(CALIBRATION_LEVELS) + 0.5) / CALIBRATION_LEVELS
        observed = (p[None, :] <= levels[:, None]).mean(axis=1)
        central = np.abs(p - 0.5)
        return (
            out
            | dict.fromkeys(GAUSSIAN_ONLY)
            | {
                "calibration_error": float(np.mean(np.abs(levels - observed))),
                "coverage_68": float(np.mean(central <= 0.34)),
                "coverage_95": float(np.mean(central <= 0.475)),
            }
        )

    def params(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "tau_inv": self.tau_inv,
            "var_scale": self.var_scale,
            "knots": self.knots,
        }

    @classmethod
    def from_params(cls, params: dict[str, Any]) -> Recalibration:
        """The stored map; a checkpoint saved before the field was named `kind` holds it under "method"."""
        knots = params.get("knots")
        return cls(
            kind=str(params.get("kind", params.get("method", "none"))),
            tau_inv=float(params.get("tau_inv", 0.0)),
            var_scale=float(params.get("var_scale", 1.0)),
            knots=None if knots is None else (list(knots[0]), list(knots[1])),
        )


def fit_recalibration(
    kind: str, target: np.ndarray, mean: np.ndarray, var: np.ndarray, tau_inv: float = 0.0
) -> Recalibration:
    """The map `kind` fitted on (validation) predictions; `tau_inv` is a fixed noise term it builds on."""
    if kind not in KINDS:
        raise ConfigError(f"mc.recalibration must be one of {', '.join(KINDS)}, got {kind!r}")
    target, mean, raw = (np.asarray(a, dtype=np.float64) for a in (target, mean, var))
    base = Recalibration(kind, tau_inv=tau_inv)
    var = base.variance(raw)
    if kind == "none" or len(target) == 0:
        return base
    if kind == "tau":  # also turns a deterministic net (Var = 0) into a Gaussian predictor
        return Recalibration(kind, tau_inv=tau_inv + fit_tau_inv(target, mean, var))
    if not np.all(var > 0):
        return base
    if kind == "scale":
        scale = float(np.mean((target - mean) ** 2 / var))
        return Recalibration(kind, tau_inv=tau_inv * scale, var_scale=scale)
    return Recalibration(kind, tau_inv=tau_inv, knots=_pit_knots(base.pit(target, mean, raw)))


def _pit_knots(pit: np.ndarray) -> tuple[list[float], list[float]]:
    """Knots of the validation PITs' empirical CDF (midpoint ranks), pinned at (0, 0) and (1, 1).

    The empirical CDF of sorted PITs is already monotone: it is the isotonic regression of the
    observed on the expected coverage, without a solver.
    """
    x, counts = np.unique(np.clip(pit, 0.0, 1.0), return_counts=True)
    y = (np.cumsum(counts) - counts / 2) / len(pit)
    inner = (x > 0.0) & (x < 1.0)
    return [0.0, *x[inner].tolist(), 1.0], [0.0, *y[inner].tolist(), 1.0]


def fit_tau_inv(target: np.ndarray, mean: np.ndarray, var: np.ndarray) -> float:
    """Homoscedastic noise variance that minimises NLL (1-D bounded search in log space)."""
    scale = float(np.mean((target - mean) ** 2)) + 1e-12
    lo, hi = np.log(scale * 1e-6), np.log(scale * 10.0)
    result = minimize_scalar(
        lambda log_t: gaussian_nll(target, mean, var + np.exp(log_t)),
        bounds=(lo, hi),
        method="bounded",
        options={"xatol": 1e-4},
    )
    return float(np.exp(result.x))

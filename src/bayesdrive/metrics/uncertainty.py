"""Uncertainty metrics over a whole split, from per-frame predictive mean and variance.

Units: targets and means are curvatures in 1/m, variances in 1/m^2. The paper's mean uncertainty
error MUE = mean(|y - mu| / Var) therefore has units of m (1/m over 1/m^2); it rewards variances that
are large where errors are large. Metrics that divide by the variance are None when any variance is
zero (a deterministic network), instead of infinite.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.special import ndtr, ndtri
from scipy.stats import spearmanr

CALIBRATION_LEVELS = 20
SPARSIFICATION_STEPS = 100

VARIANCE_METRICS = (
    "mue",
    "mue_median",
    "z_abs",
    "z_sq",
    "nll",
    "calibration_error",
    "coverage_68",
    "coverage_95",
    "spearman",
    "ause",
)


def gaussian_nll(target: np.ndarray, mean: np.ndarray, var: np.ndarray) -> float:
    """Mean Gaussian negative log-likelihood: 0.5 log(2 pi Var) + (y - mu)^2 / (2 Var)."""
    return float(np.mean(0.5 * (np.log(2 * math.pi * var) + (target - mean) ** 2 / var)))


def calibration_curve(target: np.ndarray, mean: np.ndarray, var: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Expected levels p_j = (j - 1/2)/20 and the observed fraction with F(y) <= p_j (Kuleshov 2018)."""
    expected = (np.arange(CALIBRATION_LEVELS) + 0.5) / CALIBRATION_LEVELS
    cdf = ndtr((target - mean) / np.sqrt(var))
    observed = (cdf[None, :] <= expected[:, None]).mean(axis=1)
    return expected, observed


def calibration_error(target: np.ndarray, mean: np.ndarray, var: np.ndarray) -> float:
    """Mean absolute gap between expected and observed quantile coverage over the 20 levels."""
    expected, observed = calibration_curve(target, mean, var)
    return float(np.mean(np.abs(expected - observed)))


def interval_coverage(target: np.ndarray, mean: np.ndarray, var: np.ndarray, level: float) -> float:
    """Fraction of targets inside the central Gaussian interval of probability `level`."""
    half_width = ndtri(0.5 + level / 2) * np.sqrt(var)
    return float(np.mean(np.abs(target - mean) <= half_width))


def sparsification_curves(
    target: np.ndarray, mean: np.ndarray, var: np.ndarray, steps: int = SPARSIFICATION_STEPS
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """RMSE of what remains after removing the most uncertain (or, for the oracle, most wrong) fractions.

    Both curves are divided by the RMSE of the whole split, so they start at 1.
    """
    sq_err = (target - mean) ** 2
    n = len(sq_err)
    fractions = np.arange(steps) / steps

    def curve(order: np.ndarray) -> np.ndarray:
        kept_sorted = sq_err[order]  # ascending in the sort key: keep the first n - removed
        csum = np.concatenate([[0.0], np.cumsum(kept_sorted)])
        keep = np.maximum(n - np.floor(fractions * n).astype(int), 1)
        return np.sqrt(csum[keep] / keep)

    total = math.sqrt(float(np.mean(sq_err))) or 1.0
    by_uncertainty = curve(np.argsort(var, kind="stable")) / total
    oracle = curve(np.argsort(sq_err, kind="stable")) / total
    return fractions, by_uncertainty, oracle


def ause(target: np.ndarray, mean: np.ndarray, var: np.ndarray) -> float:
    """Area between the uncertainty and oracle sparsification curves over removed fractions [0, 1)."""
    fractions, by_uncertainty, oracle = sparsification_curves(target, mean, var)
    return float(np.mean(by_uncertainty - oracle))


def rmse(target: np.ndarray, pred: np.ndarray | float) -> float:
    """Root mean squared error of `pred` (per frame, or one constant) against `target`."""
    return float(np.sqrt(np.mean((target - pred) ** 2)))


def rmse_zero(target: np.ndarray) -> float:
    """The RMSE of predicting zero curvature: what a network that learned nothing scores."""
    return rmse(target, 0.0)


def regression_metrics(target: np.ndarray, mean: np.ndarray) -> dict[str, float]:
    return {"rmse": rmse(target, mean), "mae": float(np.mean(np.abs(target - mean)))}


def baseline_rmse(target: np.ndarray, train_mean: float) -> dict[str, float]:
    """What a network that learned nothing scores: predict zero curvature, or the training mean."""
    return {"rmse_zero": rmse_zero(target), "rmse_mean": rmse(target, train_mean)}


def uncertainty_metrics(target: np.ndarray, mean: np.ndarray, var: np.ndarray) -> dict[str, float | None]:
    """Every variance-based metric of the README, or None for each when some variance is not positive."""
    target, mean, var = (np.asarray(a, dtype=np.float64) for a in (target, mean, var))
    out: dict[str, float | None] = {"sharpness": float(np.sqrt(np.mean(var)))}
    if len(var) == 0 or not np.all(var > 0):
        return out | dict.fromkeys(VARIANCE_METRICS)
    abs_err = np.abs(target - mean)
    ratio = abs_err / var
    z = (target - mean) / np.sqrt(var)
    rho = spearmanr(abs_err, np.sqrt(var)).statistic if len(var) > 1 else float("nan")
    return out | {
        "mue": float(np.mean(ratio)),
        "mue_median": float(np.median(ratio)),
        "z_abs": float(np.mean(np.abs(z))),
        "z_sq": float(np.mean(z**2)),
        "nll": gaussian_nll(target, mean, var),
        "calibration_error": calibration_error(target, mean, var),
        "coverage_68": interval_coverage(target, mean, var, 0.68),
        "coverage_95": interval_coverage(target, mean, var, 0.95),
        "spearman": None if not np.isfinite(rho) else float(rho),
        "ause": ause(target, mean, var),
    }


def split_metrics(target: np.ndarray, mean: np.ndarray, var: np.ndarray) -> dict[str, float | None]:
    return regression_metrics(target, mean) | uncertainty_metrics(target, mean, var)


def split_curves(target: np.ndarray, mean: np.ndarray, var: np.ndarray) -> dict[str, dict[str, list[float]]]:
    """Reliability and sparsification curves for plots; empty when the variance is degenerate."""
    if len(var) == 0 or not np.all(var > 0):
        return {}
    expected, observed = calibration_curve(target, mean, var)
    fractions, by_uncertainty, oracle = sparsification_curves(target, mean, var)
    return {
        "reliability": {"expected": expected.tolist(), "observed": observed.tolist()},
        "sparsification": {
            "fraction_removed": fractions.tolist(),
            "rmse_by_uncertainty": by_uncertainty.tolist(),
            "rmse_oracle": oracle.tolist(),
        },
    }

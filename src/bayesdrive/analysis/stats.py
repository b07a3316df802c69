"""Small statistics for comparing groups of seeds: bootstrap CI, Welch t, Mann-Whitney U, Holm.

Groups are small (3-10 seeds), so every test reports n, and a test that is undefined for the data
(n < 2, no variance) returns NaN instead of a misleading number.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike
from scipy import stats

BOOTSTRAP_RESAMPLES = 10_000


def _values(values: ArrayLike) -> np.ndarray:
    a = np.asarray(values, dtype=np.float64).ravel()
    return a[np.isfinite(a)]


def bootstrap_ci(
    values: ArrayLike, level: float = 0.95, resamples: int = BOOTSTRAP_RESAMPLES, seed: int = 0
) -> tuple[float, float]:
    """Percentile bootstrap CI of the mean from a seeded Generator; NaN for fewer than 2 values."""
    a = _values(values)
    if len(a) < 2:
        return math.nan, math.nan
    rng = np.random.default_rng(seed)
    means = a[rng.integers(0, len(a), size=(resamples, len(a)))].mean(axis=1)
    lo, hi = np.quantile(means, [(1 - level) / 2, (1 + level) / 2])
    return float(lo), float(hi)


def describe(values: ArrayLike, seed: int = 0) -> dict[str, float | int]:
    """n, mean, sample std (ddof 1) and the 95% bootstrap CI of the mean."""
    a = _values(values)
    lo, hi = bootstrap_ci(a, seed=seed)
    return {
        "n": int(len(a)),
        "mean": float(a.mean()) if len(a) else math.nan,
        "std": float(a.std(ddof=1)) if len(a) > 1 else math.nan,
        "ci_lo": lo,
        "ci_hi": hi,
    }


def prob_less(a: ArrayLike, b: ArrayLike) -> float:
    """P(A < B) + P(A = B) / 2 over all pairs: the common-language effect size of Mann-Whitney U."""
    a, b = _values(a), _values(b)
    if not len(a) or not len(b):
        return math.nan
    diff = a[:, None] - b[None, :]
    return float(np.mean(diff < 0) + 0.5 * np.mean(diff == 0))


def welch(a: ArrayLike, b: ArrayLike) -> tuple[float, float]:
    """Welch's t statistic and two-sided p; NaN when a group has n < 2 or neither group varies."""
    a, b = _values(a), _values(b)
    if len(a) < 2 or len(b) < 2 or (np.ptp(a) == 0 and np.ptp(b) == 0):
        return math.nan, math.nan
    result = stats.ttest_ind(a, b, equal_var=False)
    return float(result.statistic), float(result.pvalue)


def mann_whitney(a: ArrayLike, b: ArrayLike) -> tuple[float, float]:
    """Mann-Whitney U of A (two-sided) and its p; NaN when a group is empty."""
    a, b = _values(a), _values(b)
    if not len(a) or not len(b):
        return math.nan, math.nan
    result = stats.mannwhitneyu(a, b, alternative="two-sided")
    return float(result.statistic), float(result.pvalue)


def holm(pvalues: Sequence[float]) -> list[float]:
    """Holm-Bonferroni adjusted p-values (step-down, monotone, at most 1); NaN stays NaN, not counted."""
    p = np.asarray(pvalues, dtype=np.float64)
    out = np.full(len(p), np.nan)
    valid = np.flatnonzero(np.isfinite(p))
    m = len(valid)
    order = valid[np.argsort(p[valid], kind="stable")]
    running = 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (m - rank) * p[i]))
        out[i] = running
    return out.tolist()


def compare(a: ArrayLike, b: ArrayLike) -> dict[str, float | int]:
    """Both tests and the effect size for one pair of groups (p-values not yet corrected)."""
    t, p_t = welch(a, b)
    u, p_u = mann_whitney(a, b)
    return {
        "n_a": len(_values(a)),
        "n_b": len(_values(b)),
        "welch_t": t,
        "welch_p": p_t,
        "mwu_u": u,
        "mwu_p": p_u,
        "p_a_less_b": prob_less(a, b),
    }

"""Small statistics for comparing groups of seeds: bootstrap CI, Welch t, Mann-Whitney U, Holm, and the
paired tests of a design where seed s of one arm and seed s of the other share init, data order and
augmentation (paired t, Wilcoxon signed-rank on the per-seed differences), with the smallest difference
such a design detects.

Groups are small (3-10 seeds), so every test reports n, and a test that is undefined for the data
(n < 2, no variance) returns NaN instead of a misleading number.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike
from scipy import optimize, stats

BOOTSTRAP_RESAMPLES = 10_000
ALPHA, POWER = 0.05, 0.8
TEST_KINDS = ("welch", "mwu", "paired_t", "wilcoxon")  # each a Holm family: `<kind>_p` in the test rows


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


def paired_t(d: ArrayLike) -> tuple[float, float]:
    """One-sample t of the differences against 0 (= scipy's ttest_rel of the pairs); NaN for n < 2 or
    differences that do not vary (the t statistic is then infinite or undefined)."""
    d = _values(d)
    if len(d) < 2 or np.ptp(d) <= 1e-12 * np.max(np.abs(d)):  # constant up to rounding (1.1 - 2.1 vs -1)
        return math.nan, math.nan
    result = stats.ttest_1samp(d, 0.0)
    return float(result.statistic), float(result.pvalue)


def wilcoxon(d: ArrayLike) -> tuple[float, float]:
    """Wilcoxon signed-rank W of the differences and its two-sided p (scipy chooses how: exact for
    small n without ties or zeros); NaN when there is no difference at all."""
    d = _values(d)
    if not len(d) or np.all(d == 0):
        return math.nan, math.nan
    result = stats.wilcoxon(d)
    return float(result.statistic), float(result.pvalue)


def paired(a: ArrayLike, b: ArrayLike, seed: int = 0) -> dict[str, float | int]:
    """Tests of the per-pair differences a - b (pairs with a non-finite side dropped) and the bootstrap
    CI of their mean, the paired effect size."""
    a, b = (np.asarray(x, dtype=np.float64).ravel() for x in (a, b))
    d = (a - b)[np.isfinite(a) & np.isfinite(b)]
    t, p_t = paired_t(d)
    w, p_w = wilcoxon(d)
    lo, hi = bootstrap_ci(d, seed=seed)
    return {
        "n_pairs": int(len(d)),
        "mean_diff": float(d.mean()) if len(d) else math.nan,
        "diff_sd": float(d.std(ddof=1)) if len(d) > 1 else math.nan,
        "diff_ci_lo": lo,
        "diff_ci_hi": hi,
        "paired_t": t,
        "paired_t_p": p_t,
        "wilcoxon_w": w,
        "wilcoxon_p": p_w,
    }


def _detectable(se: float, df: float, alpha: float, power: float) -> float:
    """The true difference a two-sided t test (standard error `se`, `df` degrees of freedom) rejects at
    level alpha with probability `power`: the noncentral-t power equation solved for the noncentrality."""
    if not (math.isfinite(se) and se > 0 and math.isfinite(df) and df >= 1):
        return math.nan
    crit = stats.t.ppf(1 - alpha / 2, df)

    def shortfall(nc: float) -> float:  # the far tail underflows to NaN for large nc: it is 0 there
        return float(stats.nct.sf(crit, df, nc) + np.nan_to_num(stats.nct.sf(crit, df, -nc)) - power)

    hi = crit + 10.0
    while shortfall(hi) < 0:  # few degrees of freedom at a small alpha need a noncentrality far past crit
        hi *= 4
        if hi > 1e9:
            return math.nan
    return float(optimize.brentq(shortfall, 0.0, hi) * se)


def mde_paired(sd_diff: float, n: int, alpha: float = ALPHA, power: float = POWER) -> float:
    """Smallest mean difference the paired t test of n pairs detects, given the differences' sd."""
    return _detectable(sd_diff / math.sqrt(n), n - 1, alpha, power) if n >= 2 else math.nan


def mde_welch(
    sd_a: float, n_a: int, sd_b: float, n_b: int, alpha: float = ALPHA, power: float = POWER
) -> float:
    """Smallest difference of means Welch's test detects, given each group's sd (Welch-Satterthwaite df)."""
    if n_a < 2 or n_b < 2:
        return math.nan
    va, vb = sd_a**2 / n_a, sd_b**2 / n_b
    if not va + vb > 0:
        return math.nan
    df = (va + vb) ** 2 / (va**2 / (n_a - 1) + vb**2 / (n_b - 1))
    return _detectable(math.sqrt(va + vb), df, alpha, power)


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

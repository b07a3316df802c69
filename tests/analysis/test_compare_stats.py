"""Statistics on inputs with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats as sps

from bayesdrive.analysis import stats


def test_holm_known_answer_and_nan_outside_the_family() -> None:
    # sorted: 0.005*4 = 0.02, 0.01*3 = 0.03, 0.03*2 = 0.06, 0.04*1 = 0.04 -> monotone 0.06
    assert stats.holm([0.01, 0.04, 0.03, 0.005]) == pytest.approx([0.03, 0.06, 0.06, 0.02])
    adjusted = stats.holm([0.01, math.nan, 0.02])  # family of 2: 0.02, max(0.02, 0.02)
    assert (
        adjusted[0] == pytest.approx(0.02) and math.isnan(adjusted[1]) and adjusted[2] == pytest.approx(0.02)
    )
    assert stats.holm([0.6, 0.9]) == [1.0, 1.0]


def test_effect_size_counts_pairs_and_half_ties() -> None:
    assert stats.prob_less([1, 2], [3, 4]) == 1.0
    assert stats.prob_less([3, 4], [1, 2]) == 0.0
    assert stats.prob_less([1, 3], [2, 3]) == pytest.approx((1 + 1 + 0 + 0.5) / 4)


def test_welch_and_mann_whitney_match_scipy_and_refuse_degenerate_input() -> None:
    a, b = [1.0, 2.0, 3.5, 2.2], [4.0, 5.5, 4.1]
    t, p = stats.welch(a, b)
    ref = sps.ttest_ind(a, b, equal_var=False)
    assert (t, p) == pytest.approx((ref.statistic, ref.pvalue))
    u, p_u = stats.mann_whitney([1, 2, 3], [4, 5, 6])
    assert u == 0 and p_u == pytest.approx(0.1)  # exact: 2 of the 20 orderings are this extreme
    assert all(math.isnan(v) for v in stats.welch([1.0], [2.0, 3.0]))
    assert all(math.isnan(v) for v in stats.welch([2.0, 2.0], [2.0, 2.0]))


def test_bootstrap_ci_is_seeded_and_covers_the_mean() -> None:
    values = np.random.default_rng(1).normal(10.0, 2.0, size=12)
    lo, hi = stats.bootstrap_ci(values, seed=3)
    assert (lo, hi) == stats.bootstrap_ci(values, seed=3)
    assert lo < values.mean() < hi and hi - lo < 4 * values.std()
    assert stats.bootstrap_ci(values, seed=4) != (lo, hi)
    assert all(math.isnan(v) for v in stats.bootstrap_ci([1.0]))
    d = stats.describe([1.0, 2.0, math.nan, 3.0])
    assert d["n"] == 3 and d["mean"] == 2.0 and d["std"] == 1.0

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


A = [10.2, 11.9, 9.4, 12.8, 10.1, 11.1, 9.9, 12.2]
B = [10.9, 12.3, 10.3, 13.4, 10.0, 11.6, 10.2, 13.0]  # differences: 8 distinct sizes, one positive


def test_paired_tests_match_scipy_on_fixed_numbers() -> None:
    p = stats.paired(A, B)
    d = np.subtract(A, B)
    assert p["n_pairs"] == 8 and p["mean_diff"] == pytest.approx(d.mean())
    assert p["diff_sd"] == pytest.approx(d.std(ddof=1))
    ref_t = sps.ttest_rel(A, B)
    assert (p["paired_t"], p["paired_t_p"]) == pytest.approx((ref_t.statistic, ref_t.pvalue))
    ref_w = sps.wilcoxon(d)
    assert (p["wilcoxon_w"], p["wilcoxon_p"]) == pytest.approx((ref_w.statistic, ref_w.pvalue))
    # by hand: one positive difference (+0.1, the smallest |d|, rank 1) of 8: W = 1, and exactly
    # 2 * 2 of the 2^8 sign patterns have W <= 1, so p = 4 / 256
    assert p["wilcoxon_w"] == 1 and p["wilcoxon_p"] == pytest.approx(4 / 256)
    assert p["diff_ci_lo"] < d.mean() < p["diff_ci_hi"] < 0
    # unpaired, the same numbers show nothing: the seed-to-seed spread hides the shift
    assert stats.welch(A, B)[1] > 0.3 and p["paired_t_p"] < 0.01


def test_paired_pairs_only_finite_values_and_refuses_degenerate_differences() -> None:
    p = stats.paired([1.0, math.nan, 3.0, 4.0], [0.5, 2.0, 2.0, math.inf])
    assert p["n_pairs"] == 2 and p["mean_diff"] == pytest.approx(0.75)
    constant = stats.paired([1.1, 2.1, 3.1], [2.1, 3.1, 4.1])  # differences -1 up to rounding
    assert math.isnan(constant["paired_t_p"]) and constant["wilcoxon_p"] == pytest.approx(0.25)
    none = stats.paired([1.0, 2.0], [1.0, 2.0])
    assert math.isnan(none["paired_t_p"]) and math.isnan(none["wilcoxon_p"])
    assert math.isnan(stats.paired([1.0], [2.0])["paired_t_p"])


def test_detectable_difference_against_a_hand_computation() -> None:
    # hand: (t_0.975,9 + t_0.8,9) * sd / sqrt(n) = (2.2622 + 0.8834) / sqrt(10) = 0.9947 (the normal
    # approximation of the noncentral t, a little low); the exact solution has power 0.8
    mde = stats.mde_paired(1.0, 10)
    assert mde == pytest.approx((2.262157 + 0.883029) / math.sqrt(10), rel=3e-3)
    crit = sps.t.ppf(0.975, 9)
    nc = mde / (1.0 / math.sqrt(10))
    assert sps.nct.sf(crit, 9, nc) + sps.nct.cdf(-crit, 9, nc) == pytest.approx(0.8, abs=1e-6)
    assert stats.mde_paired(0.004, 10) == pytest.approx(0.004 * mde)  # in the metric's units
    assert stats.mde_paired(1.0, 10, alpha=0.05 / 13) > 1.4 * mde  # a family's alpha asks for more
    # Welch with equal groups: se = sd sqrt(2 / n), df = 2 (n - 1)
    welch = stats.mde_welch(1.0, 10, 1.0, 10)
    assert welch == pytest.approx((sps.t.ppf(0.975, 18) + sps.t.ppf(0.8, 18)) * math.sqrt(0.2), rel=3e-3)
    # 3 seeds at the alpha of a 435-test family: far past the critical value, still power 0.8
    alpha, few = 0.05 / 435, stats.mde_paired(1.0, 3, alpha=0.05 / 435)
    crit = sps.t.ppf(1 - alpha / 2, 2)
    assert few > 50 and sps.nct.sf(crit, 2, few * math.sqrt(3)) == pytest.approx(0.8, abs=1e-6)
    assert math.isnan(stats.mde_paired(1.0, 1)) and math.isnan(stats.mde_paired(0.0, 5))
    assert math.isnan(stats.mde_welch(1.0, 1, 1.0, 5))

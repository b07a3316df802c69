"""The replay's novelty, conformal and either rules against a hand-computed trace: s per frame, the
hand-over latency after a corrupted stretch begins, the shares inside and outside it, equal-share rows."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bayesdrive.control.blend import ConformalShare, EitherShare, NoveltyShare, ShareRule
from bayesdrive.control.recorded import Stretches, equal_share_rules, rule_rows

# Two drives at 10 Hz. Drive a (frames 0-9) is corrupted on frames 3-7 (0.3-0.7 s): its p-value drops
# at 0.4 s, its interval widens at 0.5 s, after the errors, and stays wide to 0.8 s. Drive b (frames
# 10-13) is corrupted throughout and no rule ever hands over there.
P = [0.5, 0.5, 0.5, 0.5, 0.01, 0.01, 0.5, 0.5, 0.5, 0.5] + [0.5] * 4
HALF_WIDTH = [0.001] * 5 + [0.02] * 4 + [0.001] + [0.001] * 4
CORRUPTED = [False] * 3 + [True] * 5 + [False] * 2 + [True] * 4
TIMES = [0.1 * i for i in range(10)] + [0.1 * i for i in range(4)]
DRIVES = [np.arange(10), np.arange(10, 14)]
EXPECTED = {  # s per frame of each rule at delta 0.05, tolerance 0.01
    "novelty": [0, 0, 0, 0, 1, 1, 0, 0, 0, 0] + [0] * 4,
    "conformal": [0, 0, 0, 0, 0, 1, 1, 1, 1, 0] + [0] * 4,
    "either": [0, 0, 0, 0, 1, 1, 1, 1, 1, 0] + [0] * 4,
}


def _trace_rows() -> tuple[list[dict], list[np.ndarray]]:
    n = len(P)
    target, mean, human = np.zeros(n), np.full(n, 0.01), np.zeros(n)  # the network off by 0.01 1/m
    novelty, conformal = NoveltyShare(0.05, "gmm"), ConformalShare(0.01, 0.95)
    values = {"novelty_p": np.array(P), "half_width": np.array(HALF_WIDTH)}
    stretches = Stretches.of(np.array(CORRUPTED), np.array(TIMES), DRIVES)
    rules = [novelty, conformal, EitherShare(novelty, conformal)]
    return rule_rows(target, mean, human, rules, values, stretches=stretches)


def test_each_rule_hands_over_on_the_hand_computed_frames() -> None:
    rows, shares = _trace_rows()
    assert [r["share"] for r in rows] == ["novelty", "conformal", "either"]
    for row, s in zip(rows, shares, strict=True):
        np.testing.assert_array_equal(s, EXPECTED[row["share"]])
        assert row["mean_share"] == pytest.approx(np.mean(EXPECTED[row["share"]]))
        # the blend is the network's command (error 0.01) where s = 0 and the human's (0) where s = 1
        assert row["rmse"] == pytest.approx(0.01 * math.sqrt(1 - row["mean_share"]))
    either = rows[2]
    assert (either["delta"], either["tolerance"], either["level"], either["score"]) == (
        0.05,
        0.01,
        0.95,
        "gmm",
    )
    assert either["kappa"] is None and either["target_share"] is None


def test_latency_and_shares_inside_and_outside_the_stretches() -> None:
    rows = {r["share"]: r for r in _trace_rows()[0]}
    expected = {  # (latency of drive a's stretch, share in its 9 corrupted frames, share in the 5 clean)
        "novelty": (0.1, 2 / 9, 0.0),  # p drops one frame after the stretch begins
        "conformal": (0.2, 3 / 9, 1 / 5),  # the interval widens later, and stays wide past its end
        "either": (0.1, 4 / 9, 1 / 5),
    }
    for share, (latency, inside, outside) in expected.items():
        row = rows[share]
        assert row["latencies_s"][0] == pytest.approx(latency)
        assert row["latencies_s"][1] is None and row["missed"] == 1  # drive b: never handed over
        assert row["latency_s"] is None  # the worst stretch was missed
        assert row["share_in"] == pytest.approx(inside) and row["share_out"] == pytest.approx(outside)


def test_without_a_stretch_the_latency_columns_are_null() -> None:
    stretches = Stretches.of(np.zeros(4, bool), np.arange(4) * 0.1, [np.arange(4)])
    (row,), _ = rule_rows(
        np.zeros(4), np.zeros(4), np.zeros(4), [NoveltyShare(0.05, "gmm")], {"novelty_p": np.full(4, 0.01)},
        stretches=stretches,
    )  # fmt: skip
    assert row["latency_s"] is row["missed"] is row["share_in"] is row["share_out"] is None
    assert row["mean_share"] == 1.0


def test_a_stretch_already_handed_over_has_latency_zero_and_the_worst_is_reported() -> None:
    corrupted = np.array([False, True, True, False, True, True, True])
    stretches = Stretches.of(corrupted, np.arange(7) * 0.5, [np.arange(7)])
    assert stretches.runs == ((1, 3), (4, 7))
    out = stretches.handover(np.array([1.0, 0.6, 0.0, 0.0, 0.0, 0.2, 0.5]))
    assert out["latencies_s"] == [0.0, 1.0] and out["latency_s"] == 1.0 and out["missed"] == 0


def test_every_rule_is_set_to_the_same_mean_share() -> None:
    rng = np.random.default_rng(0)
    n = 400
    values = {
        "var": rng.uniform(0, 4e-4, n),
        "half_width": rng.uniform(0.001, 0.03, n),
        "novelty_p": (rng.permutation(n) + 1) / (n + 1.0),  # distinct conformal p-values
    }
    for target in (0.0, 0.05, 0.2):
        rules = equal_share_rules(values, target, mode="variance", var_unit=4e-4, level=0.95, score="gmm")
        assert [type(r) for r in rules] == [ShareRule, ConformalShare, NoveltyShare, EitherShare]
        shares = {r.mode: float(np.mean(r.share(r.reading(values)))) for r in rules}
        assert shares["conformal"] == shares["novelty"] == target  # no ties: exactly target * n frames
        assert target - 0.002 <= shares["variance"] <= target
        assert target - 2 / n <= shares["either"] <= target  # the union of two parts, each at one share
    either = rules[-1]
    assert isinstance(either, EitherShare)
    both = (
        np.mean(either.novelty.share(values["novelty_p"])),
        np.mean(either.conformal.share(values["half_width"])),
    )
    assert both[0] == both[1] < 0.2  # its parts flag as many frames each, fewer than the union
    novelty = rules[2]
    assert isinstance(novelty, NoveltyShare) and novelty.delta == pytest.approx(80 / 401)  # p <= delta on 80

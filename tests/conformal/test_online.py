"""The trackers of bayesdrive.conformal.online against closed forms, the papers' update rules and bounds."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bayesdrive.conformal.online import (
    ACI,
    ConformalConfig,
    DtACI,
    Pool,
    build_tracker,
    conformal_quantile,
    run_tracker,
)
from bayesdrive.errors import ConfigError

POOL_1_TO_19 = [float(v) for v in range(1, 20)]


@pytest.mark.parametrize(
    ("alpha", "expected"),
    [
        (0.05, 19.0),  # k = ceil(20 * 0.95) = 19: the largest score
        (0.1, 18.0),  # k = ceil(20 * 0.9) = 18
        (0.5, 10.0),  # k = ceil(20 * 0.5) = 10
        (1e-4, math.inf),  # k = 20 > n: no finite threshold covers 1 - alpha
        (0.0, math.inf),
        (-0.2, math.inf),  # aci's alpha_t below 0: unbounded
        (1.0, -math.inf),  # k = 0: the empty interval: nothing is held, not even a score of 0
        (1.5, -math.inf),
    ],
)
def test_conformal_quantile_is_the_ceil_n_plus_one_rank(alpha: float, expected: float) -> None:
    assert conformal_quantile(POOL_1_TO_19, alpha) == expected


def test_pool_keeps_the_most_recent_scores_sorted() -> None:
    pool = Pool([5.0, 1.0, 4.0, 2.0], size=3)  # keeps 1, 4, 2: the last three
    assert pool.sorted == [1.0, 2.0, 4.0]
    pool.add(3.0)  # 1.0 is the oldest and leaves
    assert pool.sorted == [2.0, 3.0, 4.0] and list(pool.recent) == [4.0, 2.0, 3.0]
    assert pool.level_needed(3.0) == pytest.approx(1 - 1 / 4)  # one score below: rank 1 of n + 1 = 4


def _literal_aci(
    calibration: np.ndarray, scores: np.ndarray, alpha: float, gamma: float, size: int, delay: int
) -> list[float]:
    """Gibbs & Candes (2021), written out: alpha_{t+1} = alpha_t + gamma (alpha - err_t), err_t =
    1{score_t > Q_{1-alpha_t}(pool_t)}, the pool the `size` most recent scores (calibration first), a label
    arriving `delay` frames late."""

    def quantile(pool: list[float], level: float) -> float:
        k = math.ceil((len(pool) + 1) * level)
        if k > len(pool):
            return math.inf  # alpha_t <= 1 / (n + 1): the whole line
        if k < 1:
            return -math.inf  # alpha_t >= 1: the empty set, which every score misses
        return sorted(pool)[k - 1]

    pool = [float(s) for s in calibration[-size:]]
    alpha_t, alphas, thresholds = alpha, [], []
    for t in range(len(scores)):
        alphas.append(alpha_t)
        thresholds.append(quantile(pool, 1 - alpha_t))
        if t >= delay:
            err = float(scores[t - delay] > thresholds[t - delay])
            alpha_t = alpha_t + gamma * (alpha - err)
            pool = [*pool, float(scores[t - delay])][-size:]
    return alphas


@pytest.mark.parametrize("delay", [0, 2])
def test_aci_alpha_path_is_gibbs_and_candes_update(delay: int) -> None:
    rng = np.random.default_rng(5)
    calibration = np.abs(rng.normal(size=150))
    scale = np.where(np.arange(600) < 300, 1.0, 2.5)  # a shift, so alpha_t moves well away from alpha
    scores = np.abs(rng.normal(size=600)) * scale
    cfg = ConformalConfig(kind="aci", step=0.02, pool_size=120)
    tracker = build_tracker(cfg, calibration, level=0.9)
    assert isinstance(tracker, ACI)
    run_tracker(tracker, scores, delay)
    expected = _literal_aci(calibration, scores, 0.1, 0.02, 120, delay)
    np.testing.assert_allclose(tracker.history, expected, rtol=0, atol=1e-12)
    assert np.ptp(expected) > 0.1  # the path did move: the comparison is not of two constants


@pytest.mark.filterwarnings("ignore::UserWarning")  # MAPIE: update()'s deprecated arguments
def test_aci_long_run_coverage_agrees_with_mapie() -> None:
    """MAPIE's ACI (TimeSeriesRegressor, method="aci", a prefit estimator, its scores rolled with each
    label) on the same residuals: its interval takes two order statistics of the pool (lower and upper
    bound apart) and clips alpha_t to [0, 1], so the alpha paths part after a few dozen frames; the
    long-run coverage, before and after the noise doubles, must agree."""
    regression = pytest.importorskip(
        "mapie.regression", reason="MAPIE is not installed: the cross-check of ACI against it is skipped"
    )
    if not hasattr(regression, "TimeSeriesRegressor"):
        pytest.skip("this MAPIE has no mapie.regression.TimeSeriesRegressor (the 1.x API)")
    from sklearn.dummy import DummyRegressor

    rng = np.random.default_rng(11)
    residual_cal = rng.normal(size=500)
    residual = rng.normal(size=2000) * np.where(np.arange(2000) < 1000, 1.0, 2.0)
    x_cal, x = np.zeros((500, 1)), np.zeros((2000, 1))
    zero = DummyRegressor(strategy="constant", constant=0.0).fit(x_cal, np.zeros(500))
    mapie = regression.TimeSeriesRegressor(zero, method="aci", cv="prefit").fit(x_cal, residual_cal)
    held = []
    for i in range(len(residual)):
        one, y = x[i : i + 1], residual[i : i + 1]
        _, bounds = mapie.predict(one, confidence_level=0.9, allow_infinite_bounds=True)
        held.append(bool(bounds[0, 0, 0] <= residual[i] <= bounds[0, 1, 0]))
        mapie.adapt_conformal_inference(one, y, gamma=0.01, confidence_level=0.9)
        mapie.update(one, y)
    ours = build_tracker(ConformalConfig(kind="aci", step=0.01, pool_size=500), np.abs(residual_cal), 0.9)
    ours_held = np.abs(residual) <= run_tracker(ours, np.abs(residual))
    for part in (slice(0, 1000), slice(1000, None)):
        assert float(np.mean(held[part])) == pytest.approx(float(np.mean(ours_held[part])), abs=0.01)


def test_aci_long_run_miscoverage_meets_its_finite_sample_bound() -> None:
    """Gibbs & Candes 2021, Prop. 4.1: |mean err - alpha| <= (max(alpha_1, 1 - alpha_1) + gamma) / (gamma T)
    for any sequence, here scores that exceed everything seen for half the drive, then fall below it."""
    alpha, gamma, frames = 0.1, 0.05, 1000
    t = np.arange(frames)
    scores = np.where(t < frames // 2, 1e3 + t, 1e-3 / (t + 1.0))
    tracker = ACI(Pool(np.linspace(0.01, 1.0, 100), 50), alpha, gamma)
    q = run_tracker(tracker, scores)
    deviation = abs(float(np.mean(scores > q)) - alpha)
    bound = (max(alpha, 1 - alpha) + gamma) / (gamma * frames)
    assert deviation <= bound
    assert deviation >= bound / 2  # the sequence is adversarial: the bound is nearly reached
    history = np.array(tracker.history)
    assert history.min() >= -gamma - 1e-12 and history.max() <= 1 + gamma + 1e-12  # Lemma 4.1's range


def test_dtaci_weights_stay_a_probability_vector() -> None:
    rng = np.random.default_rng(3)
    calibration = np.abs(rng.normal(size=300))
    scores = np.abs(rng.normal(size=1500)) * np.where(np.arange(1500) < 700, 1.0, 3.0)
    tracker = build_tracker(ConformalConfig(kind="dtaci", pool_size=300), calibration, level=0.9)
    assert isinstance(tracker, DtACI)
    floor = tracker.sigma / len(tracker.gammas)
    spread = 0.0
    for s in scores:
        q = tracker.threshold()
        tracker.update(float(s), q)
        assert abs(tracker.weights.sum() - 1.0) < 1e-12
        assert np.all(tracker.weights >= floor * (1 - 1e-12))  # the fixed share never lets one expert die
        spread = max(spread, float(np.ptp(tracker.weights)))
    assert spread > 0.1  # the experts were told apart: the weights did move


def test_pid_steps_its_threshold_by_eta_times_the_largest_recent_score() -> None:
    calibration = np.arange(1.0, 20.0)  # split threshold at alpha 0.1: 18; the largest recent score: 19
    tracker = build_tracker(ConformalConfig(kind="pid", step=0.1), calibration, level=0.9)
    q = run_tracker(tracker, np.array([100.0, 0.0, 0.0]))  # a miss (B = 19), then a hit (B = 100 now)
    np.testing.assert_allclose(q, [18.0, 18.0 + 1.9 * 0.9, 18.0 + 1.9 * 0.9 - 10.0 * 0.1], rtol=1e-12)
    short = build_tracker(ConformalConfig(kind="pid", step=0.1, interval=2), calibration, level=0.9)
    run_tracker(short, np.array([0.0, 0.0, 0.0]))
    assert list(short.recent) == [0.0, 0.0]  # B_t forgets all but the last `interval` scores


def test_pid_starts_at_the_pool_max_where_the_pool_is_too_small_for_the_level() -> None:
    tracker = build_tracker(ConformalConfig(kind="pid", step=0.1), np.arange(1.0, 20.0), level=0.99)
    np.testing.assert_allclose(run_tracker(tracker, np.array([0.0, 0.0])), [19.0, 19.0 - 1.9 * 0.01])


@pytest.mark.parametrize(
    ("kwargs", "line"),
    [
        ({"step": 0.0}, "conformal.step must be > 0, got 0.0"),
        ({"step": -1.0}, "conformal.step must be > 0, got -1.0"),
        ({"levels": [0.68, 1.0]}, "conformal.levels must be a list of levels in (0, 1), got [0.68, 1.0]"),
        ({"levels": [0.0]}, "conformal.levels must be a list of levels in (0, 1), got [0.0]"),
        ({"levels": []}, "conformal.levels must be a list of levels in (0, 1), got []"),
        ({"delay": -1}, "conformal.delay must be >= 0, got -1"),
        (
            {"kind": "conformal"},
            "conformal.kind must be one of none, split, aci, dtaci, pid, got 'conformal'",
        ),
        ({"window_s": 0.0}, "conformal.window_s must be > 0, got 0.0"),
        (
            {"score": "studentized"},
            "conformal.score must be one of auto, normalized, residual, got 'studentized'",
        ),
    ],
)
def test_config_refuses_a_bad_value_in_one_line(kwargs: dict, line: str) -> None:
    with pytest.raises(ConfigError) as err:
        ConformalConfig(**kwargs)
    assert str(err.value) == line

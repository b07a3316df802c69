import math

import numpy as np
import pytest

from bayesdrive.metrics import baseline_rmse, convergence_summary, split_curves, split_metrics
from bayesdrive.metrics.uncertainty import ause, calibration_curve, sparsification_curves


def test_hand_computed_case() -> None:
    target = np.array([1.0, 2.0, 4.0])
    mean = np.array([1.0, 1.0, 2.0])
    var = np.array([1.0, 4.0, 1.0])
    m = split_metrics(target, mean, var)
    assert m["rmse"] == pytest.approx(math.sqrt((0 + 1 + 4) / 3))
    assert m["mae"] == pytest.approx(1.0)
    # MUE = mean(|y - mu| / Var) = (0/1 + 1/4 + 2/1) / 3
    assert m["mue"] == pytest.approx((0 + 0.25 + 2) / 3)
    assert m["mue_median"] == pytest.approx(0.25)
    z = np.array([0.0, 0.5, 2.0])
    assert m["z_abs"] == pytest.approx(z.mean())
    assert m["z_sq"] == pytest.approx((z**2).mean())
    assert m["nll"] == pytest.approx(np.mean(0.5 * np.log(2 * np.pi * var) + 0.5 * z**2))
    assert m["sharpness"] == pytest.approx(math.sqrt(2.0))
    assert m["coverage_68"] == pytest.approx(2 / 3)  # |z| <= 0.994 for the first two
    assert m["coverage_95"] == pytest.approx(2 / 3)  # |z| = 2 > 1.96
    # ranks of |err| (1, 2, 3) against ranks of sigma (1.5, 3, 1.5): covariance 0
    assert m["spearman"] == pytest.approx(0.0, abs=1e-12)


def test_perfectly_calibrated_gaussian() -> None:
    rng = np.random.default_rng(0)
    n = 200_000
    mean = rng.normal(size=n)
    sigma = rng.uniform(0.5, 2.0, size=n)
    target = mean + sigma * rng.standard_normal(n)
    m = split_metrics(target, mean, sigma**2)
    assert m["z_abs"] == pytest.approx(math.sqrt(2 / math.pi), abs=0.005)  # 0.798
    assert m["z_sq"] == pytest.approx(1.0, abs=0.01)
    assert m["calibration_error"] < 0.005
    assert m["coverage_68"] == pytest.approx(0.68, abs=0.005)
    assert m["coverage_95"] == pytest.approx(0.95, abs=0.005)
    assert m["spearman"] > 0.2  # larger sigma, larger errors


def test_overconfident_predictions_are_miscalibrated() -> None:
    rng = np.random.default_rng(1)
    target = rng.normal(size=50_000)
    expected, observed = calibration_curve(target, np.zeros_like(target), np.full_like(target, 0.01))
    assert observed[0] > expected[0] + 0.3 and observed[-1] < expected[-1] - 0.3
    assert split_metrics(target, np.zeros_like(target), np.full_like(target, 0.01))["calibration_error"] > 0.2


def test_sparsification_oracle_and_ause() -> None:
    err = np.array([4.0, 3.0, 2.0, 1.0])
    target, mean = err, np.zeros(4)
    # variance ranks frames exactly like the error: the curve equals the oracle, AUSE = 0
    assert ause(target, mean, err**2) == pytest.approx(0.0)
    # inverted ranking: removes the best frames first, positive AUSE
    assert ause(target, mean, 1 / err) > 0.3
    fractions, by_unc, oracle = sparsification_curves(target, mean, err**2)
    assert len(fractions) == 100 and by_unc[0] == pytest.approx(1.0)
    assert oracle[50] == pytest.approx(math.sqrt((1 + 4) / 2) / math.sqrt(30 / 4))


def test_zero_variance_reports_null_not_infinity() -> None:
    target, mean = np.array([0.1, -0.2]), np.array([0.0, 0.0])
    m = split_metrics(target, mean, np.zeros(2))
    assert m["rmse"] > 0 and m["sharpness"] == 0.0
    for key in ("mue", "nll", "calibration_error", "z_abs", "spearman", "ause"):
        assert m[key] is None
    assert split_curves(target, mean, np.zeros(2)) == {}


def test_baselines() -> None:
    b = baseline_rmse(np.array([1.0, -1.0, 3.0]), train_mean=1.0)
    assert b["rmse_zero"] == pytest.approx(math.sqrt(11 / 3))
    assert b["rmse_mean"] == pytest.approx(math.sqrt((0 + 4 + 4) / 3))


def test_convergence_summary() -> None:
    c = convergence_summary([1.0, 0.5, 0.21, 0.2, 0.205], reference_loss=2.0)
    assert c["best_val_loss"] == 0.2 and c["best_epoch"] == 4
    assert c["epochs_to_converge"] == 3  # 0.21 is within 5% of 0.2
    assert c["val_loss_auc"] == pytest.approx(np.mean([1.0, 0.5, 0.21, 0.2, 0.205]) / 2.0)
    assert convergence_summary([], 1.0)["epochs_to_converge"] is None
    assert convergence_summary([1.0, float("nan")], 1.0)["best_val_loss"] is None

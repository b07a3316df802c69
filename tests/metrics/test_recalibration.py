import numpy as np
import pytest

from bayesdrive.metrics.recalibration import Recalibration, fit_recalibration
from bayesdrive.metrics.uncertainty import calibration_error, interval_coverage


def overconfident(n: int, seed: int, factor: float = 9.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Targets whose true variance is `factor` times the predicted one."""
    rng = np.random.default_rng(seed)
    mean = rng.normal(0.0, 0.01, n)
    var = rng.uniform(0.5, 2.0, n) * 1e-6
    return mean + rng.normal(0.0, 1.0, n) * np.sqrt(factor * var), mean, var


def test_variance_scale_recovers_the_missing_factor() -> None:
    target, mean, var = overconfident(20000, 0)
    recal = fit_recalibration("scale", target, mean, var)
    assert recal.var_scale == pytest.approx(9.0, rel=0.03)
    assert np.allclose(recal.variance(var), recal.var_scale * var)


def test_each_map_fitted_on_validation_calibrates_held_out_frames() -> None:
    val, test = overconfident(4000, 1), overconfident(4000, 2)
    raw = calibration_error(*test)
    assert interval_coverage(*test, 0.95) < 0.6
    for kind in ("tau", "scale", "isotonic"):
        metrics = fit_recalibration(kind, *val).metrics(*test)
        assert metrics["calibration_error"] < raw / 3, kind
        assert 0.93 < metrics["coverage_95"] < 0.97, kind


def test_isotonic_keeps_the_variance_and_drops_the_gaussian_only_metrics() -> None:
    val, test = overconfident(2000, 3), overconfident(2000, 4)
    recal = fit_recalibration("isotonic", *val)
    knots_x, knots_y = recal.knots
    assert knots_x[0] == 0.0 and knots_x[-1] == 1.0 and np.all(np.diff(knots_y) >= 0)
    metrics = recal.metrics(*test)
    assert metrics["nll"] is None and metrics["z_sq"] is None
    assert metrics["sharpness"] == pytest.approx(np.sqrt(np.mean(test[2])))


def test_a_map_survives_the_checkpoint_round_trip() -> None:
    recal = fit_recalibration("isotonic", *overconfident(500, 5), tau_inv=1e-7)
    again = Recalibration.from_params(recal.params())
    target, mean, var = overconfident(300, 6)
    assert again == recal
    assert np.array_equal(again.pit(target, mean, var), recal.pit(target, mean, var))


def test_a_map_stored_under_the_old_field_name_reads_back() -> None:
    """Checkpoints written before the field was named `kind` hold it under "method"."""
    recal = fit_recalibration("scale", *overconfident(500, 5))
    old = {"method" if k == "kind" else k: v for k, v in recal.params().items()}
    assert "kind" not in old and Recalibration.from_params(old) == recal


def test_none_keeps_the_raw_variance_plus_the_fixed_tau() -> None:
    target, mean, var = overconfident(100, 7)
    recal = fit_recalibration("none", target, mean, var, tau_inv=2e-6)
    assert np.allclose(recal.variance(var), var + 2e-6)


def test_an_unknown_kind_names_the_key() -> None:
    with pytest.raises(ValueError, match="mc.recalibration must be one of"):
        fit_recalibration("platt", *overconfident(10, 8))

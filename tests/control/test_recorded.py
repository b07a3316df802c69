"""Shared control on recorded frames: one step rule, one unit of kappa, for replay and evaluate alike."""

import numpy as np
import pytest

from bayesdrive.control.recorded import FALLBACK_DT, frame_dt, kappa_rows


def test_the_step_comes_from_hz_else_the_time_stamps_else_the_fallback() -> None:
    assert frame_dt(np.array([0.0, 0.1, 0.2]), hz=20) == 0.05
    assert frame_dt(np.array([0.0, 0.1, 0.2])) == pytest.approx(0.1)
    assert frame_dt(np.array([3.0])) == frame_dt(np.array([1.0, 1.0])) == FALLBACK_DT


def test_unitless_kappa_is_the_m2_kappa_times_the_variance_unit() -> None:
    rng = np.random.default_rng(0)
    target = rng.normal(scale=0.02, size=50)
    mean, human = target + rng.normal(scale=0.01, size=50), target.copy()
    var, unit = rng.uniform(0, 4e-4, size=50), 4e-4
    (row,) = kappa_rows(target, mean, var, human, [0.5], var_unit=unit)
    s = np.clip(0.5 / unit * var, 0, 1)  # the same rule with kappa in m^2 against the raw variance
    assert row["mean_share"] == pytest.approx(s.mean())
    assert row["rmse"] == pytest.approx(np.sqrt(np.mean(((1 - s) * mean + s * human - target) ** 2)))
    assert "interventions" not in row
    rows = kappa_rows(target, mean, var, human, [0.5], var_unit=unit, intervention=(0.5, 0))
    assert rows[0]["interventions"] >= 0

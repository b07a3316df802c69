import math

import numpy as np
import pytest

from bayesdrive.data import Vehicle
from bayesdrive.errors import ConfigError

MKZ = Vehicle("mkz", steering_ratio=14.8, wheelbase_m=2.8498)


def test_mkz_curvature_matches_the_bicycle_formula() -> None:
    angle = 0.5  # rad of steering wheel, left
    assert MKZ.curvature_from_wheel(angle) == pytest.approx(math.tan(0.5 / 14.8) / 2.8498, rel=1e-12)
    assert MKZ.curvature_from_wheel(-angle) == pytest.approx(-math.tan(0.5 / 14.8) / 2.8498)


def test_inverse_turns_a_curvature_command_back_into_the_wheel_angle() -> None:
    angles = np.linspace(-7.0, 7.0, 29)
    np.testing.assert_allclose(MKZ.wheel_from_curvature(MKZ.curvature_from_wheel(angles)), angles, atol=1e-12)


def test_label_kinds_agree() -> None:
    v = Vehicle(steering_ratio=15.0, wheelbase_m=2.7, max_wheel_angle_deg=25.0)
    assert v.to_curvature(np.array([90.0]), "wheel_angle_deg")[0] == pytest.approx(
        v.to_curvature(np.array([math.pi / 2]), "wheel_angle_rad")[0]
    )
    # A normalised label of 1 is the maximum road-wheel angle: no steering ratio involved.
    assert v.to_curvature(np.array([1.0]), "normalised")[0] == pytest.approx(math.tan(math.radians(25)) / 2.7)
    assert v.to_curvature(np.array([0.02]), "curvature")[0] == 0.02
    with pytest.raises(ConfigError, match="^data.source.reader.label_kind must be one of"):
        v.to_curvature(np.array([1.0]), "degrees")


def test_vehicle_rejects_non_positive_geometry() -> None:
    with pytest.raises(ConfigError, match="^vehicle.wheelbase_m must be > 0, got 0.0$"):
        Vehicle(wheelbase_m=0.0)

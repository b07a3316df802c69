"""Steering geometry: every label becomes the inverse turning radius 1/R in 1/m, positive = left.

A kinematic bicycle with wheelbase L turning its front road wheels by delta drives a circle of radius
R = L / tan(delta). The steering wheel turns `steering_ratio` times as far as the road wheels, so a
steering-wheel angle theta gives 1/R = tan(theta / ratio) / L. `wheel_angle` below always means the
steering-wheel angle; `normalised` labels are fractions of the maximum road-wheel angle.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bayesdrive.errors import ConfigError, check

LABEL_KINDS = ("curvature", "wheel_angle_rad", "wheel_angle_deg", "normalised")


@dataclass(frozen=True)
class Vehicle:
    """Steering ratio (steering wheel : road wheel), wheelbase in m, maximum road-wheel angle in degrees."""

    name: str = "generic"
    steering_ratio: float = 15.0
    wheelbase_m: float = 2.7
    max_wheel_angle_deg: float = 25.0

    def __post_init__(self) -> None:
        for key in ("steering_ratio", "wheelbase_m", "max_wheel_angle_deg"):
            check(float(getattr(self, key)) > 0, f"vehicle.{key}", "> 0", getattr(self, key))

    def curvature_from_road_wheel(self, delta_rad: np.ndarray | float) -> np.ndarray:
        return np.tan(np.asarray(delta_rad, dtype=np.float64)) / self.wheelbase_m

    def curvature_from_wheel(self, theta_rad: np.ndarray | float) -> np.ndarray:
        """1/R = tan(theta / ratio) / wheelbase for a steering-wheel angle theta (rad, + = left)."""
        return self.curvature_from_road_wheel(np.asarray(theta_rad, dtype=np.float64) / self.steering_ratio)

    def wheel_from_curvature(self, curvature: np.ndarray | float) -> np.ndarray:
        """The steering-wheel angle (rad, + = left) that drives a curvature command (1/m): the inverse."""
        return self.steering_ratio * np.arctan(np.asarray(curvature, dtype=np.float64) * self.wheelbase_m)

    def to_curvature(self, values: np.ndarray, kind: str) -> np.ndarray:
        """Labels of `kind` (positive = left) as curvature in 1/m."""
        v = np.asarray(values, dtype=np.float64)
        if kind == "curvature":
            return v
        if kind == "wheel_angle_rad":
            return self.curvature_from_wheel(v)
        if kind == "wheel_angle_deg":
            return self.curvature_from_wheel(np.radians(v))
        if kind == "normalised":
            return self.curvature_from_road_wheel(v * np.radians(self.max_wheel_angle_deg))
        raise ConfigError(
            f"data.source.reader.label_kind must be one of {', '.join(LABEL_KINDS)}, got {kind!r}"
        )

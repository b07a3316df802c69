"""The closed-loop world: a procedural road, a kinematic bicycle on it, and the camera frame it sees.

The car lives in road (Frenet) coordinates, as the renderer does: arc position s along the centreline,
lateral offset e (m, + = left of the centre) and heading error psi (rad, + = left of the road's heading).
The kinematic bicycle turns its front wheels by delta = wheel angle / steering ratio and so drives the
curvature tan(delta) / wheelbase; in road coordinates

    ds/dt = v cos(psi) / (1 - k(s) e),  de/dt = v sin(psi),  dpsi/dt = v tan(delta) / L - k(s) ds/dt.

The steering wheel follows its command with a rate limit and stops at the vehicle's maximum angle.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from bayesdrive.data.conditions import parse_condition
from bayesdrive.data.synthetic import ARC_STEP_M, Camera, curvature_profile, render_frame, road_lateral
from bayesdrive.data.vehicle import Vehicle
from bayesdrive.errors import ConfigError


@dataclass(frozen=True)
class Road:
    """Curvature k(s) (1/m) on the renderer's arc grid, with its heading and small-angle lateral profile."""

    curvature: np.ndarray
    heading: np.ndarray
    left: np.ndarray

    @classmethod
    def generate(cls, length_m: float, seed: int) -> Road:
        k = curvature_profile(length_m, np.random.default_rng([seed, 0x524F4144]))
        return cls(k, *road_lateral(k))

    @property
    def length_m(self) -> float:
        return (len(self.curvature) - 1) * ARC_STEP_M

    def curvature_at(self, s: float) -> float:
        return float(np.interp(s, np.arange(len(self.curvature)) * ARC_STEP_M, self.curvature))

    def centreline_xy(self) -> np.ndarray:
        """(N, 2) top-view centreline, integrated exactly from the heading (for plots)."""
        xy = np.cumsum(np.stack([np.cos(self.heading), np.sin(self.heading)], axis=1), axis=0) * ARC_STEP_M
        return np.vstack([[0.0, 0.0], xy[:-1]])

    def to_xy(self, s: np.ndarray, e: np.ndarray) -> np.ndarray:
        """Top-view points at arc positions s, offset e to the left of the centreline."""
        grid = np.arange(len(self.curvature)) * ARC_STEP_M
        centre = self.centreline_xy()
        h = np.interp(s, grid, self.heading)
        x = np.interp(s, grid, centre[:, 0]) - np.sin(h) * e
        y = np.interp(s, grid, centre[:, 1]) + np.cos(h) * e
        return np.stack([x, y], axis=1)


@dataclass(frozen=True)
class CarState:
    s: float = 0.0
    e: float = 0.0
    psi: float = 0.0
    wheel: float = 0.0  # steering-wheel angle, rad (+ = left)


@dataclass(frozen=True)
class Bicycle:
    """Kinematic bicycle with a rate-limited, saturating steering wheel, integrated at `dt` (s)."""

    vehicle: Vehicle
    speed_mps: float = 15.0
    max_wheel_rate_deg_s: float = 360.0

    def __post_init__(self) -> None:
        if not self.speed_mps > 0:
            raise ConfigError(f"sim.speed_mps must be > 0, got {self.speed_mps!r}")
        if not self.max_wheel_rate_deg_s > 0:
            raise ConfigError(f"sim.max_wheel_rate_deg_s must be > 0, got {self.max_wheel_rate_deg_s!r}")

    def step(self, state: CarState, curvature_cmd: float, road: Road, dt: float) -> CarState:
        veh = self.vehicle
        target = float(veh.wheel_from_curvature(curvature_cmd))
        max_wheel = np.radians(veh.max_wheel_angle_deg) * veh.steering_ratio
        rate = np.radians(self.max_wheel_rate_deg_s) * dt
        wheel = float(np.clip(np.clip(target, state.wheel - rate, state.wheel + rate), -max_wheel, max_wheel))
        k_car = float(veh.curvature_from_wheel(wheel))
        k_road = road.curvature_at(state.s)
        v = self.speed_mps
        ds = v * np.cos(state.psi) / max(1.0 - k_road * state.e, 0.1)
        return replace(
            state,
            s=state.s + ds * dt,
            e=state.e + v * np.sin(state.psi) * dt,
            psi=state.psi + (v * k_car - k_road * ds) * dt,
            wheel=wheel,
        )


@dataclass(frozen=True)
class CarCamera:
    """What the car's camera draws: the renderer's camera, a fixed road width and fixed look for a drive."""

    size: tuple[int, int] = (66, 200)
    half_width_m: float = 2.5
    camera: Camera = Camera()

    def frame(self, road: Road, state: CarState, condition: str, seed: int) -> np.ndarray:
        # One look per drive (lighting, colours, texture), so frames change only with the pose.
        look = np.random.default_rng([seed, 0x4C4F4F4B])
        return render_frame(
            road.heading,
            road.left,
            state.s,
            self.size,
            look,
            self.camera,
            offset=-state.e,
            yaw=state.psi,
            half_width=self.half_width_m,
            conditions=parse_condition(condition),
        )

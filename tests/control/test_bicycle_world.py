import numpy as np
import pytest

from bayesdrive.control.world import Bicycle, CarState, Road, parse_condition
from bayesdrive.data.conditions import Conditions
from bayesdrive.data.synthetic import render_frame
from bayesdrive.data.vehicle import Vehicle


def test_driving_the_road_curvature_keeps_the_centreline():
    road, bike = Road.generate(400.0, 3), Bicycle(Vehicle(), speed_mps=15.0)
    state = CarState()
    for _ in range(300):
        state = bike.step(state, road.curvature_at(state.s), road, 0.05)
    assert state.s == pytest.approx(225.0, rel=1e-3)
    assert abs(state.e) < 0.05 and abs(state.psi) < 0.01


def test_steering_wheel_is_rate_limited_and_saturates():
    veh = Vehicle(steering_ratio=15.0, wheelbase_m=2.7, max_wheel_angle_deg=25.0)
    bike = Bicycle(veh, max_wheel_rate_deg_s=360.0)
    road = Road.generate(400.0, 0)
    state = bike.step(CarState(), 1.0, road, 0.05)  # far beyond the lock
    assert state.wheel == pytest.approx(np.radians(18.0))  # 360 deg/s * 0.05 s
    for _ in range(100):
        state = bike.step(state, 1.0, road, 0.05)
    assert state.wheel == pytest.approx(np.radians(25.0) * 15.0)
    assert veh.curvature_from_wheel(veh.wheel_from_curvature(0.01)) == pytest.approx(0.01)


def test_constant_curvature_offset_grows_on_a_straight():
    road, bike = Road(np.zeros(2000), np.zeros(2000), np.zeros(2000)), Bicycle(Vehicle())
    state = CarState()
    for _ in range(20):
        state = bike.step(state, 0.002, road, 0.05)
    assert state.e > 0 and state.psi > 0  # + curvature turns left


def test_pose_kwargs_reproduce_the_drawn_frame():
    road = Road.generate(400.0, 3)
    rng = np.random.default_rng(11)
    drawn = render_frame(road.heading, road.left, 20.0, (33, 100), rng)
    rng = np.random.default_rng(11)
    pose = {
        "offset": rng.normal(0.0, 0.25),
        "yaw": rng.normal(0.0, 0.01),
        "half_width": rng.uniform(1.7, 3.4),
    }
    pinned = render_frame(road.heading, road.left, 20.0, (33, 100), rng, **pose)
    np.testing.assert_array_equal(drawn, pinned)


def test_offset_moves_the_road_in_the_frame():
    road = Road(np.zeros(2000), np.zeros(2000), np.zeros(2000))

    def centre_column(offset):
        frame = render_frame(
            road.heading,
            road.left,
            0.0,
            (66, 200),
            np.random.default_rng(0),
            offset=offset,
            yaw=0.0,
            half_width=2.5,
        ).astype(float)
        white = np.flatnonzero(frame[40].mean(axis=1) > 180)  # the two edge lines, ~12 m ahead
        return (white.min() + white.max()) / 2

    assert centre_column(0.0) == pytest.approx(99.5, abs=1.0)
    assert centre_column(1.0) < 99.5 - 10  # car right of the centre: the road lies to its left


def test_condition_names():
    assert parse_condition("clear") == Conditions()
    assert parse_condition("night+fog") == Conditions(time="night", weather="fog")
    with pytest.raises(ValueError, match="sim.conditions"):
        parse_condition("snow")

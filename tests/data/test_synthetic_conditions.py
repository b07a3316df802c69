"""The built-in world renders every condition, tags every frame, and keeps the plain world unchanged."""

import numpy as np
import pytest

from bayesdrive.data import SyntheticSource
from bayesdrive.data.conditions import ROADS, TIMES, WEATHERS, Conditions, draw_conditions
from bayesdrive.data.synthetic import curvature_profile, render_frame, road_lateral

EVERYTHING = {
    "road": dict.fromkeys(ROADS, 1.0),
    "time": dict.fromkeys(TIMES, 1.0),
    "weather": dict.fromkeys(WEATHERS, 1.0),
    "shadows": 0.5,
    "vehicle_ahead": 0.5,
}


@pytest.fixture(scope="module")
def track() -> tuple[np.ndarray, np.ndarray]:
    return road_lateral(curvature_profile(400.0, np.random.default_rng(2)))


def frame(track, **cond) -> np.ndarray:
    return render_frame(*track, 40.0, (66, 200), np.random.default_rng(9), conditions=Conditions(**cond))


def test_plain_conditions_render_as_no_conditions(track) -> None:
    plain = render_frame(*track, 40.0, (66, 200), np.random.default_rng(9))
    np.testing.assert_array_equal(plain, frame(track))


def test_each_condition_changes_the_frame_the_way_it_should(track) -> None:
    day = frame(track).astype(float)
    assert frame(track, time="night").mean() < 0.5 * day.mean()
    assert frame(track, time="dusk").mean() < day.mean()
    fog = frame(track, weather="fog").astype(float)

    def row_contrast(x: np.ndarray) -> float:  # road against grass across each far ground row
        return float(x[16:40].mean(axis=2).std(axis=1).mean())

    assert row_contrast(fog) < 0.8 * row_contrast(day)
    rain = frame(track, weather="rain").astype(float)
    assert np.abs(np.diff(rain, axis=1)).mean() != np.abs(np.diff(day, axis=1)).mean()
    for cond in ({"road": "highway"}, {"road": "unmarked"}, {"shadows": True}, {"vehicle_ahead": True}):
        assert not np.array_equal(frame(track, **cond), day.astype(np.uint8)), cond
    unmarked = frame(track, road="unmarked").astype(float)
    assert (unmarked[40:].min(axis=2) > 200).sum() < (day[40:].min(axis=2) > 200).sum()  # no white paint


def test_world_tags_every_frame_with_every_condition(tmp_path) -> None:
    src = SyntheticSource(
        train_drives=2, val_drives=1, test_drives=1, frames_per_drive=30, conditions=EVERYTHING
    )
    frames = src.load(str(tmp_path))
    assert set(frames.tags) == {"road", "time", "weather", "shadows", "traffic"}
    assert set(frames.tags["road"]) == set(ROADS)
    assert set(frames.tags["time"]) == set(TIMES)
    assert set(frames.tags["weather"]) == set(WEATHERS)
    assert set(frames.tags["traffic"]) == {"vehicle_ahead", "open_road"}
    night = frames.tags["time"] == "night"
    assert np.asarray(frames.images)[night].mean() < np.asarray(frames.images)[~night].mean()
    again = src.load(str(tmp_path))  # cached with its tags
    np.testing.assert_array_equal(again.tags["weather"], frames.tags["weather"])


def test_no_mix_is_the_plain_world(tmp_path) -> None:
    frames = SyntheticSource(
        train_drives=1, val_drives=1, test_drives=1, frames_per_drive=4, conditions=None, camera_jitter=None
    ).load(str(tmp_path))
    assert set(frames.tags["time"]) == {"day"} and set(frames.tags["road"]) == {"rural"}


def test_a_bad_mix_names_its_key() -> None:
    with pytest.raises(ValueError, match=r"conditions.time: unknown \['noon'\]"):
        draw_conditions({"time": {"noon": 1.0}}, np.random.default_rng(0))


def test_default_world_is_plain_and_the_conditions_config_has_every_option(make_config) -> None:
    assert make_config(tiny=False).data.source.conditions is None
    mix = make_config("data=synthetic_conditions", tiny=False).data.source.conditions
    assert (set(mix.road), set(mix.time), set(mix.weather)) == (set(ROADS), set(TIMES), set(WEATHERS))

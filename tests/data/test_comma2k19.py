"""comma2k19: HEVC frames by index through PyAV, and the reader's CAN-interpolated labels, on a tiny route
the tests encode themselves."""

from pathlib import Path

import numpy as np
import pytest
from logfixtures import (
    K2K19_BOOT_S,
    K2K19_ROUTE,
    k2k19_colour,
    k2k19_steering,
    load_log,
    write_comma2k19,
    write_hevc,
)

from bayesdrive.data import Vehicle
from bayesdrive.data.readers import Comma2k19
from bayesdrive.data.video import decode_frames, is_video_ref, split_video_ref, video_ref
from bayesdrive.errors import ConfigError, DataError
from conftest import hydra_compose

COLOUR_TOL = 6.0  # mean-colour error of a flat frame after lossy coding; neighbours differ by 18


@pytest.fixture(scope="module")
def video(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("hevc") / "video.hevc"
    return write_hevc(path, [k2k19_colour(0, i) for i in range(12)])


def mean_colour(frame: np.ndarray) -> np.ndarray:
    return frame.reshape(-1, 3).mean(axis=0)


def test_every_frame_decodes_at_its_size_and_colour(video: Path) -> None:
    frames = list(decode_frames(str(video), range(12)))
    assert len(frames) == 12
    assert all(f.shape == (96, 128, 3) and f.dtype == np.uint8 for f in frames)
    for i, frame in enumerate(frames):
        np.testing.assert_allclose(mean_colour(frame), k2k19_colour(0, i), atol=COLOUR_TOL)


def test_a_subset_comes_in_the_requested_order_repeats_included(video: Path) -> None:
    wanted = [1, 4, 4, 9, 11]
    frames = list(decode_frames(str(video), wanted))
    got = [mean_colour(f) for f in frames]
    for i, colour in zip(wanted, got, strict=True):
        np.testing.assert_allclose(colour, k2k19_colour(0, i), atol=COLOUR_TOL)
    assert frames[1] is not frames[2]
    np.testing.assert_array_equal(frames[1], frames[2])


def test_an_index_past_the_end_names_the_file_after_the_frames_before_it(video: Path) -> None:
    frames = decode_frames(str(video), [10, 12])
    np.testing.assert_allclose(mean_colour(next(frames)), k2k19_colour(0, 10), atol=COLOUR_TOL)
    with pytest.raises(ValueError, match=rf"{video}: frame 12 is past the end of the video \(12 frames\)"):
        next(frames)


def test_descending_indices_are_refused_at_the_call(video: Path) -> None:
    with pytest.raises(ValueError, match="ascending"):
        decode_frames(str(video), [3, 2])


def test_a_file_pyav_cannot_open_is_a_value_error_naming_it(tmp_path: Path) -> None:
    junk = tmp_path / "video.hevc"
    junk.write_bytes(b"not a video stream at all")
    with pytest.raises(ValueError, match=f"{junk}: PyAV cannot open it"):
        list(decode_frames(str(junk), [0]))
    with pytest.raises(FileNotFoundError):
        list(decode_frames(str(tmp_path / "absent.hevc"), [0]))


def test_video_refs_have_two_parts_where_hdf5_refs_have_three() -> None:
    ref = video_ref("/d/r|t/3/video.hevc", 7)
    assert ref == "/d/r|t/3/video.hevc::7" and is_video_ref(ref)
    assert split_video_ref(ref) == ("/d/r|t/3/video.hevc", 7)
    assert not is_video_ref("/d/camera/a.h5::X::7") and not is_video_ref("/d/img/7.jpg")
    with pytest.raises(ValueError, match="not a video frame ref"):
        split_video_ref("/d/camera/a.h5::X::7")


def test_labels_are_the_can_angle_interpolated_at_each_frame_time(tmp_path: Path) -> None:
    route = write_comma2k19(tmp_path / "k2k19")
    table = Comma2k19(root=str(tmp_path / "k2k19")).read()  # a chunk's parent: segments found below
    assert len(table.refs) == 24 and not table.bad and table.kind == "wheel_angle_deg"
    frame_t = K2K19_BOOT_S + np.arange(24) / 20.0
    np.testing.assert_allclose(table.time_s, frame_t)
    # CAN samples sit 4 ms after each 10 ms tick, 0.5 deg apart: a frame 6 ms past the sample before it
    # lies 60 % of the way to the next one (the nearest sample alone would be 0.2 deg off).
    can_t = np.arange(frame_t[0] - 0.046, frame_t[11] + 0.05, 0.01)
    np.testing.assert_allclose(table.label[:12], np.interp(frame_t[:12], can_t, k2k19_steering(can_t)))
    np.testing.assert_allclose(table.label, 50.0 * (frame_t - K2K19_BOOT_S), atol=1e-9)
    assert set(table.drive) == {K2K19_ROUTE}
    assert list(table.tags["segment"]) == ["0"] * 12 + ["1"] * 12
    assert table.refs[13] == video_ref(route / "1" / "video.hevc", 1)
    assert table.origin[13] == f"{route / '1'} frame 1"
    flipped = Comma2k19(root=str(route / "1"), sign=-1.0).read()  # one segment as root
    np.testing.assert_allclose(flipped.label, -table.label[12:])


def test_segments_follow_their_number_not_their_name(tmp_path: Path) -> None:
    write_comma2k19(tmp_path, segments=(9, 10), frames=3)
    table = Comma2k19(root=str(tmp_path)).read()
    assert list(table.tags["segment"]) == ["9"] * 3 + ["10"] * 3
    assert np.all(np.diff(table.time_s) > 0)


def test_a_frame_far_from_every_can_sample_is_bad(tmp_path: Path) -> None:
    route = write_comma2k19(tmp_path, gap_at=(1, 5))
    table = Comma2k19(root=str(route)).read()
    assert len(table.refs) == 23
    (origin, reason), *rest = table.bad
    assert not rest and origin == f"{route / '1'} frame 5"
    assert reason == "the nearest CAN steering_angle sample is 0.124 s away (max_gap_s 0.1)"
    assert origin not in table.origin and f"{route / '1'} frame 4" in table.origin
    assert not Comma2k19(root=str(route), max_gap_s=0.2).read().bad
    with pytest.raises(ConfigError, match="max_gap_s must be > 0"):
        Comma2k19(root=str(route), max_gap_s=0.0).read()


def test_non_finite_times_and_angles_are_bad_frames(tmp_path: Path) -> None:
    route = write_comma2k19(tmp_path, segments=(0,), frames=4)
    seg = route / "0"
    frame_t = np.load(seg / "global_pose" / "frame_times")
    frame_t[1] = np.nan
    angle_file = seg / "processed_log" / "CAN" / "steering_angle" / "value"
    angle = np.load(angle_file)
    angle[14] = np.nan  # 6 ms before frame 2 (sample 0 is 46 ms before frame 0, 10 ms apart)
    for file, values in ((seg / "global_pose" / "frame_times", frame_t), (angle_file, angle)):
        with open(file, "wb") as f:
            np.save(f, values)
    table = Comma2k19(root=str(route)).read()
    assert table.bad == [
        (f"{seg} frame 1", "frame_times nan is not a finite number"),
        (f"{seg} frame 2", "steering_angle nan is not a finite number"),
    ]
    assert table.origin == [f"{seg} frame 0", f"{seg} frame 3"]


def test_a_missing_processed_log_file_is_one_line_naming_it(tmp_path: Path) -> None:
    route = write_comma2k19(tmp_path, frames=3)
    missing = route / "1" / "processed_log" / "CAN" / "steering_angle" / "value"
    missing.unlink()
    with pytest.raises(DataError) as err:
        Comma2k19(root=str(route)).read()
    assert str(err.value) == f"{missing} is missing"


def test_log_source_decodes_the_frames_and_flags_frame_times_past_the_video(tmp_path: Path) -> None:
    """The reader trusts frame_times; a frame the video lacks is the decoder's per-frame reason."""
    route = write_comma2k19(tmp_path / "k2k19", frames=4)
    times = route / "1" / "global_pose" / "frame_times"
    with open(times, "wb") as f:
        np.save(f, K2K19_BOOT_S + np.arange(4, 9) / 20.0)  # 5 times, 4 frames in the video
    civic = Vehicle("civic", 15.38, 2.70)
    reader = Comma2k19(root=str(route))
    frames = load_log(reader, tmp_path / "cache", vehicle=civic, size=(96, 128), on_bad_frame="skip")
    assert frames.images.shape == (8, 96, 128, 3)
    for i, image in enumerate(frames.images):
        np.testing.assert_allclose(mean_colour(image), k2k19_colour(i // 4, i % 4), atol=COLOUR_TOL)
    wheel_deg = 50.0 * np.arange(8) / 20.0
    np.testing.assert_allclose(frames.labels, np.tan(np.radians(wheel_deg) / 15.38) / 2.70, rtol=1e-5)
    [skipped] = frames.skipped
    assert skipped["origin"] == f"{route / '1'} frame 4"
    hevc = route / "1" / "video.hevc"
    assert f"{hevc}: frame 4 is past the end of the video (4 frames)" in skipped["reason"]


def test_data_comma2k19_composes_with_the_civic_and_a_road_crop() -> None:
    cfg = hydra_compose("data=comma2k19", "data.root=logs")
    assert (cfg.vehicle.name, cfg.vehicle.steering_ratio, cfg.vehicle.wheelbase_m) == ("civic", 15.38, 2.70)
    assert cfg.data.source.reader._target_ == "bayesdrive.data.readers.Comma2k19"
    pre = cfg.data.source.preprocess
    assert pre.crop_top < 437 < 874 - pre.crop_bottom  # the principal point's row (the horizon) is kept
    assert (cfg.data.source.split.by, cfg.data.source.split.block_s) == ("time", 60.0)

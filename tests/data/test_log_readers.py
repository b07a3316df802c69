"""Each reader on fixtures it writes, and on the real samples beside the project when present."""

import math

import numpy as np
import pytest
from logfixtures import (
    load_log,
    shared_sample,
    write_ch2_evaluation,
    write_ch2_interpolated,
    write_comma,
    write_manifest,
    write_sim_log,
    write_sully,
)

from bayesdrive.data import Vehicle
from bayesdrive.data.readers import Comma, Manifest, Sully, UdacityCh2, UdacitySim

GENERIC = Vehicle()


@pytest.mark.parametrize("style", ["relative", "absolute", "windows"])
@pytest.mark.parametrize("header", [True, False])
def test_sim_paths_and_header(tmp_path, style: str, header: bool) -> None:
    root = write_sim_log(tmp_path / "log", n=6, header=header, style=style)
    table = UdacitySim(root=str(root)).read()
    assert len(table.refs) == 6 and not table.bad
    assert all(r.startswith(str(root / "IMG")) for r in table.refs)
    # + = right in the simulator, + = left in ours.
    np.testing.assert_allclose(table.label, [-0.3 * math.sin(i / 5) for i in range(6)], atol=1e-4)
    assert table.kind == "normalised"
    assert np.all(np.diff(table.time_s) == pytest.approx(1.0))  # from the file names' timestamps


def test_sim_side_cameras_get_the_correction_toward_the_centre(tmp_path) -> None:
    root = write_sim_log(tmp_path / "log", n=4, cameras=("center", "left", "right"), steering=["0"] * 4)
    table = UdacitySim(root=str(root), cameras=("center", "left", "right"), correction=0.25).read()
    by_cam = {c: table.label[table.tags["camera"] == c] for c in ("center", "left", "right")}
    np.testing.assert_allclose(by_cam["center"], 0.0)
    np.testing.assert_allclose(by_cam["left"], -0.25)  # the left camera must steer right to recentre
    np.testing.assert_allclose(by_cam["right"], 0.25)


def test_sim_frames_are_cropped_resized_and_labelled_in_curvature(tmp_path) -> None:
    root = write_sim_log(tmp_path / "log", n=12)
    frames = load_log(UdacitySim(root=str(root)), tmp_path / "cache", crop=(60, 25))
    assert frames.images.shape == (12, 66, 200, 3) and frames.images.dtype == np.uint8
    expected = np.tan(-0.3 * np.sin(np.arange(12) / 5) * math.radians(25)) / GENERIC.wheelbase_m
    np.testing.assert_allclose(frames.labels, expected, atol=2e-5)


def test_ch2_interpolated_keeps_the_chosen_cameras(tmp_path) -> None:
    root = write_ch2_interpolated(tmp_path / "ch2", n=10)
    center = UdacityCh2(root=str(root)).read()
    both = UdacityCh2(root=str(root), cameras=("center", "left"), correction=0.1).read()
    assert len(center.refs) == 10 and len(both.refs) == 20
    assert set(center.tags["camera"]) == {"center"} and center.kind == "wheel_angle_rad"
    left = both.label[both.tags["camera"] == "left"]
    np.testing.assert_allclose(left, center.label - 0.1)
    assert center.time_s[1] - center.time_s[0] == pytest.approx(0.5)
    assert set(center.drive) == {"HMB_1"}


def test_ch2_evaluation_layout_with_mkz_geometry(tmp_path) -> None:
    root = write_ch2_evaluation(tmp_path / "eval", n=30)
    mkz = Vehicle("mkz", 14.8, 2.8498)
    frames = load_log(UdacityCh2(root=str(root)), tmp_path / "cache", vehicle=mkz)
    np.testing.assert_allclose(
        frames.labels, np.tan(-0.05 * np.arange(30) / 14.8) / 2.8498, rtol=1e-5, atol=1e-9
    )
    assert {s: int((frames.split == s).sum()) > 0 for s in ("train", "val", "test")} == dict.fromkeys(
        ("train", "val", "test"), True
    )


@pytest.mark.parametrize("dated", [False, True])
def test_sully_both_line_forms(tmp_path, dated: bool) -> None:
    root = write_sully(tmp_path / "sully", n=8, dated=dated)
    table = Sully(root=str(root)).read()
    assert len(table.refs) == 8 and table.kind == "wheel_angle_deg"
    np.testing.assert_allclose(table.label, [-10.0 * math.sin(i / 4) for i in range(8)], atol=1e-3)
    assert table.time_s[3] - table.time_s[2] == pytest.approx(1.0 if dated else 1 / 30)


def test_comma_aligns_camera_frames_through_cam1_ptr(tmp_path) -> None:
    root = write_comma(tmp_path / "comma", drives=("a", "b"), frames=6)
    table = Comma(root=str(root)).read()
    assert len(table.refs) == 12 and set(table.drive) == {"a", "b"}
    np.testing.assert_allclose(table.label[table.drive == "b"], np.arange(6) * 2.0)  # mean of 5 log rows each
    frames = load_log(Comma(root=str(root)), tmp_path / "cache", size=(160, 320))
    import h5py

    with h5py.File(root / "camera" / "b.h5") as f:
        np.testing.assert_array_equal(frames.images[6 + 2], f["X"][2].transpose(1, 2, 0))


@pytest.mark.parametrize("parquet", [False, True])
def test_manifest_csv_and_parquet_with_tags(tmp_path, parquet: bool) -> None:
    path = write_manifest(tmp_path / "m", n=9, parquet=parquet)
    reader = Manifest(
        root=str(path),
        image_column="image",
        label_column="k",
        label_kind="curvature",
        timestamp_column="t",
        tag_columns=("weather",),
    )
    frames = load_log(reader, tmp_path / "cache")
    np.testing.assert_allclose(frames.labels, [0.01 * math.sin(i / 3) for i in range(9)], rtol=1e-6)
    assert list(frames.tags["weather"][:3]) == ["rain", "clear", "clear"]
    assert frames.time_s[2] == pytest.approx(1.0)


def test_real_udacity_sim_sample() -> None:
    root = shared_sample("udacity-sim-sample")
    table = UdacitySim(root=str(root)).read()
    assert len(table.refs) == 8036 and not table.bad
    assert np.mean(table.label == 0) == pytest.approx(0.54, abs=0.01)
    gaps = np.flatnonzero(np.diff(table.time_s) > 1.0)
    assert list(gaps[:4] + 1) == [2, 28, 29, 31]  # gaps after these rows: the recording segments


def test_real_udacity_ch2_sample(tmp_path) -> None:
    root = shared_sample("udacity-ch2-sample")
    mkz = Vehicle("mkz", 14.8, 2.8498)
    frames = load_log(UdacityCh2(root=str(root)), tmp_path / "cache", vehicle=mkz, crop=(240, 40), split=None)
    assert frames.images.shape == (41, 66, 200, 3)
    assert frames.labels[0] == pytest.approx(math.tan(-0.0169280299332 / 14.8) / 2.8498, rel=1e-5)

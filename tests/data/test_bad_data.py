"""Every kind of bad input stops with one error naming the file and row, or is skipped and listed."""

import json
import logging

import numpy as np
import pytest
from logfixtures import load_log, write_sim_log

from bayesdrive.data import DrivingDataModule, LogSource, Vehicle
from bayesdrive.data.preprocess import Preprocess
from bayesdrive.data.readers import UdacitySim
from bayesdrive.data.splits import SplitSpec
from bayesdrive.errors import DataError


def sim(root) -> UdacitySim:
    return UdacitySim(root=str(root))


def test_missing_image_names_file_and_row(tmp_path) -> None:
    root = write_sim_log(tmp_path / "log", n=6)
    (root / "IMG" / sorted(p.name for p in (root / "IMG").iterdir())[2]).unlink()
    with pytest.raises(DataError, match=r"driving_log.csv row 4: image .*center_.* not found"):
        load_log(sim(root), tmp_path / "cache")


def test_undecodable_jpeg_names_file_and_row(tmp_path) -> None:
    root = write_sim_log(tmp_path / "log", n=6)
    bad = sorted((root / "IMG").iterdir())[1]
    bad.write_bytes(b"\xff\xd8 this is not a jpeg")
    with pytest.raises(DataError, match=rf"driving_log.csv row 3: image {bad} cannot be decoded"):
        load_log(sim(root), tmp_path / "cache")


def test_truncated_jpeg_is_an_error_too(tmp_path) -> None:
    root = write_sim_log(tmp_path / "log", n=6)
    bad = sorted((root / "IMG").iterdir())[4]
    bad.write_bytes(bad.read_bytes()[:300])
    with pytest.raises(DataError, match=r"row 6: image .* cannot be decoded"):
        load_log(sim(root), tmp_path / "cache")


def test_csv_without_the_steering_column(tmp_path) -> None:
    root = write_sim_log(tmp_path / "log", n=3)
    csv = root / "driving_log.csv"
    lines = csv.read_text().splitlines()
    csv.write_text("center,left,right,throttle,brake,speed\n" + "\n".join(lines[1:]))
    with pytest.raises(DataError, match=r"driving_log.csv: column 'steering' is missing"):
        load_log(sim(root), tmp_path / "cache")


@pytest.mark.parametrize("value", ["abc", "nan", "inf", "-inf", ""])
def test_label_that_is_not_a_finite_number(tmp_path, value: str) -> None:
    root = write_sim_log(tmp_path / "log", n=5, steering=["0.1", "0.2", value, "0.1", "0.0"])
    with pytest.raises(DataError, match=rf"driving_log.csv row 4: steering '{value}' is not a finite number"):
        load_log(sim(root), tmp_path / "cache")


def test_image_smaller_than_the_crop(tmp_path) -> None:
    root = write_sim_log(tmp_path / "log", n=3)
    with pytest.raises(
        DataError, match=r"row 2: image .* 320x160 pixels, smaller than the crop \(top 100 \+ bottom 80"
    ):
        load_log(sim(root), tmp_path / "cache", crop=(100, 80))


def test_empty_split_is_an_error(tmp_path) -> None:
    root = write_sim_log(tmp_path / "log", n=8)
    source = LogSource(
        reader=sim(root),
        vehicle=Vehicle(),
        preprocess=Preprocess(60, 25),
        split=SplitSpec(ratios=(1.0, 0.0, 0.0)),
        workers=1,
    )
    dm = DrivingDataModule(source, str(tmp_path / "cache"))
    with pytest.raises(DataError, match=r"data split 'val' is empty"):
        dm.setup()


def test_skip_mode_warns_counts_and_lists_the_frames(tmp_path, caplog) -> None:
    root = write_sim_log(tmp_path / "log", n=30, steering=["nan"] + [f"{0.01 * i}" for i in range(29)])
    images = sorted((root / "IMG").iterdir())
    images[5].write_bytes(b"junk")
    images[9].unlink()
    source = LogSource(
        reader=sim(root),
        vehicle=Vehicle(),
        preprocess=Preprocess(60, 25),
        split=SplitSpec(block_s=3.0, gap_s=0.5),
        on_bad_frame="skip",
        workers=1,
    )
    dm = DrivingDataModule(source, str(tmp_path / "cache"))
    with caplog.at_level(logging.WARNING):
        dm.setup()
    assert len(dm.frames.labels) == 27
    assert "skipping 2 bad frames of 30" in caplog.text  # label and missing image: before decoding
    assert "skipping 1 bad frames of 30" in caplog.text  # the undecodable one
    summary = dm.write_report(tmp_path / "run")
    listed = json.loads((tmp_path / "run" / "data" / "skipped.json").read_text())
    assert summary["skipped"] == 3 and len(listed) == 3
    assert {e["origin"].rsplit(" ", 1)[-1] for e in listed} == {"2", "7", "11"}
    assert not np.isnan(dm.frames.labels).any()


def test_unknown_bad_frame_mode(tmp_path) -> None:
    with pytest.raises(DataError, match="data.on_bad_frame must be error or skip"):
        LogSource(
            reader=sim(tmp_path),
            vehicle=Vehicle(),
            preprocess=Preprocess(),
            split=SplitSpec(),
            on_bad_frame="ignore",
        )


def test_missing_root_is_a_clear_error(tmp_path) -> None:
    with pytest.raises(DataError, match="data.root is not set"):
        UdacitySim(root=None).read()
    with pytest.raises(DataError, match="does not exist"):
        UdacitySim(root=str(tmp_path / "nowhere")).read()


def test_a_data_error_is_input_not_config() -> None:
    from bayesdrive.errors import ConfigError, InputError

    assert issubclass(DataError, InputError) and not issubclass(DataError, ConfigError)
    assert issubclass(ConfigError, InputError)

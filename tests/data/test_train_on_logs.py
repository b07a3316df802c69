"""Whole jobs on driving logs: `train.py data=<format> data.root=...` trains, evaluates and reports."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from logfixtures import shared_sample, write_ch2_evaluation, write_sim_log

from bayesdrive.apps.train import train
from bayesdrive.data import build_datamodule
from bayesdrive.errors import ConfigError, DataError

ROOT = Path(__file__).resolve().parents[2]
# A short job: one epoch, few MC samples (debug=fast shrinks the synthetic world only).
SHORT = (
    "callbacks=none",
    "logger=none",
    "trainer.max_epochs=1",
    "trainer.enable_progress_bar=false",
    "mc.samples=4",
    "mc.val_samples=2",
    "mc.precision=fp32",
    "data.source.workers=1",
)


def test_udacity_sim_fixture_trains_and_evaluates(make_config, tmp_path) -> None:
    root = write_sim_log(tmp_path / "log", n=48)
    cfg = make_config(
        "data=udacity_sim",
        f"data.root={root}",
        "data.source.split.block_s=4",
        "data.source.split.gap_s=1.5",
        *SHORT,
        output_dir=tmp_path / "run",
        tiny=False,
    )
    record = train(cfg)
    assert record["status"] == "completed"
    assert record["val"]["n"] > 0 and record["test"]["n"] > 0
    assert record["data"]["frames"]["gap"] > 0  # frames next to another split were dropped
    assert set(record["conditions"]["val"]) == {"center"}  # the camera tag
    hist = json.loads((tmp_path / "run" / "data" / "label_histogram.json").read_text())
    assert sum(sum(h["counts"]) for h in hist.values()) == sum(record["data"]["frames"][s] for s in hist)
    pred = np.load(tmp_path / "run" / "predictions" / "test.npz")
    expected = np.tan(-0.3 * np.sin(pred["index"] / 5) * np.radians(25)) / 2.7  # generic vehicle
    np.testing.assert_allclose(pred["target"], expected, atol=2e-5)


def test_udacity_ch2_uses_the_mkz_and_follows_a_vehicle_override(make_config, tmp_path) -> None:
    root = write_ch2_evaluation(tmp_path / "ch2", n=40)
    base = (
        "data=udacity_ch2",
        f"data.root={root}",
        "data.source.split.block_s=2",
        "data.source.preprocess.crop_top=12",
        "data.source.preprocess.crop_bottom=4",
        *SHORT,
    )
    cfg = make_config(*base, output_dir=tmp_path / "run", tiny=False)
    assert cfg.vehicle.name == "mkz" and cfg.vehicle.steering_ratio == 14.8
    record = train(cfg)
    assert record["status"] == "completed" and record["test"]["n"] > 0
    assert make_config(*base, "vehicle=prius", tiny=False).vehicle.name == "prius"


def test_bad_log_fails_the_job_with_the_row(make_config, tmp_path) -> None:
    root = write_sim_log(tmp_path / "log", n=10, steering=["0.1"] * 6 + ["oops"] + ["0.1"] * 3)
    cfg = make_config(
        "data=udacity_sim", f"data.root={root}", *SHORT, output_dir=tmp_path / "run", tiny=False
    )
    with pytest.raises(DataError, match="row 8: steering 'oops'"):
        train(cfg)
    assert json.loads((tmp_path / "run" / "metrics.json").read_text())["status"] == "failed"
    assert not (tmp_path / "run" / "predictions").exists()


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("data.source.split.gap_s=-1", "data.source.split.gap_s must be >= 0, got -1"),
        ("data.source.split.folds=2", "data.source.split.folds must be 0 or >= 3, got 2"),
        ("data.source.preprocess.crop_top=-5", "data.source.preprocess.crop_top must be >= 0, got -5"),
        ("vehicle.wheelbase_m=0", "vehicle.wheelbase_m must be > 0, got 0"),
    ],
)
def test_a_source_check_fails_the_job_naming_the_key(make_config, tmp_path, override, message) -> None:
    """The checks of the split, crop and vehicle run inside Hydra's instantiate; the job sees them as is."""
    root = write_sim_log(tmp_path / "log", n=4)
    cfg = make_config(
        "data=udacity_sim", f"data.root={root}", override, *SHORT, output_dir=tmp_path / "run", tiny=False
    )
    with pytest.raises(ConfigError, match=f"^{message}$"):
        train(cfg)
    failed = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert failed["status"] == "failed" and failed["error"] == f"ConfigError: {message}"


@pytest.mark.slow
def test_cli_prints_one_line_error_and_exits_non_zero(tmp_path) -> None:
    root = write_sim_log(tmp_path / "log", n=4)
    (root / "IMG" / sorted(p.name for p in (root / "IMG").iterdir())[1]).unlink()
    env = os.environ | {"OMP_NUM_THREADS": "1"}
    proc = subprocess.run(
        [
            sys.executable,
            "train.py",
            "data=udacity_sim",
            f"data.root={root}",
            *SHORT,
            f"hydra.run.dir={tmp_path / 'run'}",
        ],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
    )
    assert proc.returncode != 0
    last = proc.stderr.strip().splitlines()[-1]
    assert last.startswith("error: ") and "driving_log.csv row 3: image" in last and "not found" in last


@pytest.mark.slow
def test_real_udacity_sim_sample_trains(make_config, tmp_path) -> None:
    root = shared_sample("udacity-sim-sample")
    cfg = make_config("data=udacity_sim", f"data.root={root}", *SHORT[:-1], output_dir=tmp_path, tiny=False)
    record = train(cfg)
    assert record["status"] == "completed" and record["val"]["n"] > 800


def test_real_udacity_ch2_sample_trains(make_config, tmp_path) -> None:
    root = shared_sample("udacity-ch2-sample")
    cfg = make_config("data=udacity_ch2", f"data.root={root}", *SHORT, output_dir=tmp_path, tiny=False)
    record = train(cfg)
    assert record["status"] == "completed" and record["val"]["n"] + record["test"]["n"] == 12


def test_source_keys_reach_the_reader_not_the_datamodule(make_config, tmp_path) -> None:
    root = write_sim_log(tmp_path / "log", n=12)
    cfg = make_config("data=udacity_sim", f"data.root={root}", "data.on_bad_frame=skip", tiny=False)
    datamodule = build_datamodule(cfg.data)
    assert datamodule.source.reader.root == str(root)
    assert datamodule.source.on_bad_frame == "skip"
    assert not hasattr(datamodule, "root") and not hasattr(datamodule, "on_bad_frame")

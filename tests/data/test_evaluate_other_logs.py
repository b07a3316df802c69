"""`evaluate.py ckpt=RUN data=... data.root=OTHER`: a checkpoint on logs it never saw, fed as trained."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from logfixtures import write_ch2_evaluation
from test_train_on_logs import SHORT

from bayesdrive.apps import evaluate as evaluation
from bayesdrive.apps.train import train
from bayesdrive.errors import ConfigError
from conftest import compose_config

CROP = ("data.source.preprocess.crop_top=12", "data.source.preprocess.crop_bottom=4")


@pytest.fixture(scope="module")
def ch2_job(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """A checkpoint trained on a small CH2 log with its own crop (12 + 4 rows of 48), and that log."""
    tmp = tmp_path_factory.mktemp("ch2")
    root = write_ch2_evaluation(tmp / "logs", n=40)
    overrides = ["data=udacity_ch2", f"data.root={root}", "data.source.split.block_s=2", *CROP, *SHORT]
    cfg = compose_config([*overrides, "callbacks=model_checkpoint"], tmp / "run")
    assert train(cfg)["status"] == "completed"
    return tmp / "run", root


def evaluate_on(tmp_path: Path, job: Path, *overrides: str) -> dict:
    cfg = compose_config(
        [f"ckpt={job}", "mc.samples=4", "mc.block=2", "mc.t_grid=[2,4]", *overrides],
        tmp_path,
        config_name="evaluate",
    )
    return evaluation.evaluate(cfg)


def test_other_logs_are_cut_as_the_checkpoint_was_trained(ch2_job, tmp_path) -> None:
    job, root = ch2_job
    own = evaluate_on(tmp_path, job)["checkpoints"][0]
    # data=udacity_ch2 crops 240 + 40 rows, which 48-row frames cannot give: only the checkpoint's crop fits
    split = "data.source.split.block_s=2"  # the split of the training run, not the crop
    again = evaluate_on(tmp_path, job, "data=udacity_ch2", f"data.root={root}", split)["checkpoints"][0]
    assert again["data"] == {"source": "udacity_ch2", "root": str(root)}
    assert again["t"] == own["t"] and again["rmse_zero"] > 0
    same = again["ood"]  # its own test frames against themselves: nothing new to see
    assert same["auroc_var"] == pytest.approx(0.5) and same["n_in"] == same["n_out"] == own_test_size(job)


def own_test_size(job: Path) -> int:
    return json.loads((job / "metrics.json").read_text())["test"]["n"]


def test_split_all_takes_every_frame_of_a_short_log(ch2_job, tmp_path) -> None:
    job, _ = ch2_job
    other = write_ch2_evaluation(tmp_path / "other", n=7)  # too short for a train/val/test split
    record = evaluate_on(tmp_path, job, "data=udacity_ch2", f"data.root={other}", "split=all")
    (result,) = record["checkpoints"]
    assert result["ood"]["n_out"] == 7 and result["ood"]["n_in"] == own_test_size(job)
    assert 0.0 <= result["ood"]["auroc_var"] <= 1.0 and result["kappa"]["rmse_network"] > 0


def test_frames_that_cannot_feed_the_checkpoint_name_both(ch2_job, tmp_path) -> None:
    job, _ = ch2_job
    small = write_ch2_evaluation(tmp_path / "small", n=8, size=(64, 12))  # 12 rows < the 16-row crop
    with pytest.raises(
        ConfigError,
        match=r"data.root=.*small: its frames \(12x64x3 HxWxC\) cannot feed "
        r"checkpoint .*\.ckpt \(frames cropped by top 12 \+ bottom 4 rows to 66x200x3, rgb\)",
    ):
        evaluate_on(tmp_path, job, "data=udacity_ch2", f"data.root={small}", "split=all")
    assert not list(tmp_path.glob("*.json"))


def test_split_all_needs_other_logs(ch2_job, tmp_path) -> None:
    with pytest.raises(ConfigError, match="split=all needs data=<source> data.root=<logs>"):
        evaluate_on(tmp_path, ch2_job[0], "split=all")

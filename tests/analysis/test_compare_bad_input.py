"""Input `compare` refuses: one `error:` line naming what is wrong, exit 2, and no report folder."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from planted import plant_sweep

from bayesdrive.analysis.__main__ import main

TWO_ARMS = {"spatial": {"test/rmse": [1.0, 1.1, 1.2]}, "element": {"test/rmse": [2.0, 2.1, 2.2]}}


def refused(capsys: pytest.CaptureFixture, *args: str) -> str:
    out = Path(args[0]).parent / "report-out"
    assert main(["compare", *args, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and err.startswith("error: ")
    assert not out.exists()
    return err.strip()


def test_a_folder_without_jobs(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    (tmp_path / "empty" / "notes").mkdir(parents=True)
    (tmp_path / "empty" / "notes" / "README").write_text("nothing ran here\n")
    err = refused(capsys, str(tmp_path / "empty"))
    assert err == f"error: no training jobs (folders with .hydra/overrides.yaml) under {tmp_path / 'empty'}"


def _set_config(folder: Path, config_hash: str, **values: object) -> None:
    """Give every planted job of `folder` this config (as Hydra writes it) and hash."""
    for config in folder.glob("*/.hydra/config.yaml"):
        config.write_text(yaml.safe_dump({"task_name": "train", "seed": 0, **values}))
        record = config.parents[1] / "metrics.json"
        record.write_text(record.read_text().replace('"planted"', f'"{config_hash}"'))


def test_two_experiments_that_no_factor_tells_apart(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    short, long = tmp_path / "short", tmp_path / "long"
    plant_sweep(short, TWO_ARMS)
    plant_sweep(long, TWO_ARMS)  # the same overrides, so the same groups
    common = {"model": {"net": {"fc_widths": [1164, 100]}}, "data": {"batch_size": 32}}
    _set_config(short, "aaa", trainer={"max_epochs": 3}, **common)
    _set_config(long, "bbb", trainer={"max_epochs": 20}, **common, mc={"samples": 50})
    err = refused(capsys, str(short), str(long))
    assert "(group dropout=spatial) were run with different configs, differing in mc.samples, " in err
    assert "trainer.max_epochs, and no swept factor tells them apart" in err
    assert "seed" not in err.split("differing in")[1]  # seeds of one setting may differ


def test_a_claim_naming_a_value_no_job_has(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    plant_sweep(tmp_path / "sweep", TWO_ARMS)
    claim = {"text": "spatial wins", "metric": "test/rmse", "better": "lower", "a": {"dropout": "spatial"}}
    typo = tmp_path / "typo.yaml"
    typo.write_text(yaml.safe_dump([claim | {"b": {"dropout": "elemnt"}}]))
    err = refused(capsys, str(tmp_path / "sweep"), "--claims", str(typo))
    assert err == (
        "error: claim 'spatial wins' names dropout=elemnt, which no job has "
        "(the jobs have dropout=element, spatial)"
    )
    unswept = tmp_path / "unswept.yaml"
    unswept.write_text(yaml.safe_dump([claim | {"b": {"model/optimizer": "sgd"}}]))
    err = refused(capsys, str(tmp_path / "sweep"), "--claims", str(unswept))
    assert err.endswith("names model/optimizer=sgd, which no job has (no job sets model/optimizer)")
    fine = tmp_path / "fine.yaml"
    fine.write_text(yaml.safe_dump([claim | {"b": {"dropout": "element"}}]))
    assert main(["compare", str(tmp_path / "sweep"), "--claims", str(fine)]) == 0

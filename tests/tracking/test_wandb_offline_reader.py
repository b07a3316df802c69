"""The `.wandb` reader against runs that wandb itself wrote offline."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from bayesdrive.tracking.offline import offline_runs, raw_records, read_offline_run, run_file


@pytest.fixture
def wandb_env(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> Path:
    monkeypatch.setenv("WANDB_MODE", "offline")
    for var in ("WANDB_CACHE_DIR", "WANDB_DATA_DIR", "WANDB_CONFIG_DIR", "WANDB_ARTIFACT_DIR"):
        monkeypatch.setenv(var, str(tmp_path / "wandb-home" / var.lower()))
    return tmp_path


def test_reader_replays_what_wandb_wrote(wandb_env: Path) -> None:
    import wandb

    run = wandb.init(
        project="p",
        group="g",
        job_type="train",
        name="seed=3",
        tags=["spatial"],
        dir=str(wandb_env),
        config={"seed": 3, "dropout": {"kind": "spatial"}},
    )
    for step in range(3):
        run.log({"train/loss": 1.0 / (step + 1), "epoch": step})
    run.config.update({"notes": "n" * 70_000})  # one record across three 32 KiB blocks
    noise = np.random.default_rng(0).integers(0, 255, (200, 200, 3), dtype=np.uint8)
    run.log(
        {
            "val/figures/noise": wandb.Image(Image.fromarray(noise)),
            "val/predictions": wandb.Table(columns=["frame", "truth"], data=[[1, 0.5], [2, -0.25]]),
        }
    )
    run.summary["convergence/best_epoch"] = 2
    run.finish()

    (run_dir,) = offline_runs(wandb_env)
    got = read_offline_run(run_dir)
    assert (got.project, got.group, got.job_type, got.name, got.tags) == (
        "p",
        "g",
        "train",
        "seed=3",
        ["spatial"],
    )
    assert got.config["seed"] == 3 and got.config["dropout"] == {"kind": "spatial"}
    assert got.config["notes"] == "n" * 70_000 and run_file(run_dir).stat().st_size > 65_536
    assert [row["train/loss"] for row in got.history if "train/loss" in row] == [1.0, 0.5, 1.0 / 3]
    assert got.summary["convergence/best_epoch"] == 2 and got.summary["train/loss"] == 1.0 / 3
    media = next(row for row in got.history if "val/figures/noise" in row)
    assert media["val/figures/noise"]["_type"] == "image-file" and media["val/figures/noise"]["width"] == 200
    assert media["val/predictions"]["_type"] == "table-file" and media["val/predictions"]["nrows"] == 2
    assert any(f.startswith("media/images/val/figures/noise") for f in got.files)
    assert got.exit_code == 0


def test_corrupt_file_is_named(wandb_env: Path) -> None:
    import wandb

    run = wandb.init(project="p", dir=str(wandb_env))
    run.log({"x": 1})
    run.finish()
    run_dir = offline_runs(wandb_env)[0]
    assert read_offline_run(run_dir).exit_code == 0  # waits until wandb has flushed the file
    path = run_file(run_dir)
    data = bytearray(path.read_bytes())
    data[40] ^= 0xFF
    path.write_bytes(bytes(data))
    with pytest.raises(ValueError, match=f"{path}: corrupt record"):
        list(raw_records(path))
    path.write_bytes(b"not a run file")
    with pytest.raises(ValueError, match="not a W&B run file"):
        list(raw_records(path))

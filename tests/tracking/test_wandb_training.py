"""Tiny training jobs with `logger=wandb` written offline, read back from the run files."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from bayesdrive.analysis.__main__ import main as analysis_main
from bayesdrive.apps.train import train
from bayesdrive.tracking import offline_runs, read_offline_run
from conftest import TINY, compose_config

ROOT = Path(__file__).resolve().parents[2]
# Frames 8 m apart so that the tiny val and test drives cross curves (every figure has a spread to show).
WORLD = (
    "data.source.frames_per_drive=32",
    "data.source.frame_spacing_m=8.0",
    "model.optimizer.lr=0.001",
    "trainer.log_every_n_steps=1",
)
FAKE_KEY = "bdfakekey" + "0123456789abcdef0123456789abcde"  # 40 characters, like a W&B key
FIGURES = ("prediction_bands", "variance", "reliability", "sparsification")
METRICS = ("rmse", "mae", "nll", "mue", "calibration_error", "coverage_95", "spearman", "ause", "loss")


def _wandb_env(mp: pytest.MonkeyPatch, home: Path, mode: str = "offline") -> None:
    mp.setenv("WANDB_MODE", mode)
    for var in ("WANDB_CACHE_DIR", "WANDB_DATA_DIR", "WANDB_CONFIG_DIR", "WANDB_ARTIFACT_DIR"):
        mp.setenv(var, str(home / var.lower()))


@pytest.fixture(scope="module")
def job(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict, object]:
    """One 2-epoch job with CSV and W&B, a (fake) API key in the environment and offline mode forced."""
    out = tmp_path_factory.mktemp("wandb-job")
    with pytest.MonkeyPatch.context() as mp:
        _wandb_env(mp, tmp_path_factory.mktemp("wandb-home"))
        mp.setenv("WANDB_API_KEY", FAKE_KEY)
        cfg = compose_config(
            [
                *TINY,
                *WORLD,
                "logger=csv_wandb",
                "logger.wandb.mode=offline",
                "seed=3",
                "trainer.max_epochs=2",
                "callbacks.wandb_tracking.table_rows=20",
            ],
            out,
        )
        record = train(cfg)
    runs = offline_runs(out)
    assert len(runs) == 1 and runs[0].parent == out / "wandb"
    return out, record, read_offline_run(runs[0])


def test_run_identity_and_resolved_config(job) -> None:
    out, record, run = job
    assert run.name == ",".join(
        [*TINY, *WORLD, "seed=3", "trainer.max_epochs=2"]
    )  # logger/callbacks left out
    assert run.job_type == "train" and run.tags == ["spatial"] and run.project == "bayesdrive"
    assert run.group == f"train-{out.parent.name}_{out.name}"
    assert run.config["seed"] == 3 and run.config["dropout"]["kind"] == "spatial"
    assert run.config["trainer"]["max_epochs"] == 2 and run.config["mc"]["samples"] == 4
    assert run.config["paths"]["output_dir"] == str(out)
    assert run.exit_code == 0


def test_losses_and_every_core_metric_are_logged(job) -> None:
    _, record, run = job
    keys = run.logged_keys()
    assert {"train/loss", "train/loss_epoch", "epoch", "trainer/global_step"} <= keys
    assert {f"{split}/{m}" for split in ("val", "test") for m in METRICS} <= keys
    epoch_losses = [row["train/loss_epoch"] for row in run.history if "train/loss_epoch" in row]
    assert epoch_losses == pytest.approx(record["convergence"]["train_loss"])


def test_summary_holds_the_record(job) -> None:
    _, record, run = job
    s = run.summary
    assert s["status"] == "completed" and s["config_hash"] == record["config_hash"]
    assert s["val/rmse"] == pytest.approx(record["val"]["rmse"]) and s["test/n"] == record["test"]["n"]
    for key in ("best_val_loss", "best_epoch", "epochs_to_converge", "epochs"):
        assert s[f"convergence/{key}"] == record["convergence"][key]
    assert s["baselines/val/rmse_zero"] == pytest.approx(record["baselines"]["val"]["rmse_zero"])


def test_figures_and_predictions_table_per_evaluation(job) -> None:
    out, _, run = job
    files = offline_runs(out)[0] / "files"
    for split in ("val", "test"):
        for fig in FIGURES:
            (row,) = [
                r for r in run.history if f"{split}/figures/{fig}" in r
            ]  # one final evaluation per split
            image = row[f"{split}/figures/{fig}"]
            assert image["_type"] == "image-file" and image["width"] > 100 and image["path"] in run.files
            assert (files / image["path"]).stat().st_size == image["size"]
        table = next(r for r in run.history if f"{split}/predictions" in r)[f"{split}/predictions"]
        assert table["_type"] == "table-file" and table["nrows"] == 20
    assert "figures/loss_curves" in run.logged_keys()


def test_table_rows_are_the_evaluated_frames(job) -> None:
    import json

    out, record, run = job
    row = next(r for r in run.history if "test/predictions" in r)
    run_dir = offline_runs(out)[0]
    table = json.loads((run_dir / "files" / row["test/predictions"]["path"]).read_text())
    assert table["columns"] == ["frame", "truth", "mean", "sigma", "condition"]
    import numpy as np

    pred = np.load(out / "predictions" / "test.npz")
    where = {int(i): k for k, i in enumerate(pred["index"])}
    for frame, truth, mean, sigma, condition in table["data"]:
        k = where[frame]
        assert truth == pytest.approx(pred["target"][k]) and mean == pytest.approx(pred["mean"][k])
        assert sigma == pytest.approx(np.sqrt(pred["var"][k])) and isinstance(condition, str) and condition


def test_csv_logger_still_writes(job) -> None:
    out, _, _ = job
    assert "val/rmse" in (out / "csv" / "metrics.csv").read_text().splitlines()[0]


def test_api_key_is_in_no_output(job) -> None:
    out, _, _ = job
    leaked = [p for p in out.rglob("*") if p.is_file() and FAKE_KEY.encode() in p.read_bytes()]
    assert leaked == []
    assert any(p.suffix == ".log" for p in out.rglob("*"))  # the logs were searched too


def test_jobs_in_one_process_get_one_run_each(make_config, tmp_path: Path, monkeypatch) -> None:
    """Two jobs in one process, as a multirun runs them; the first also uploads its checkpoint."""
    _wandb_env(monkeypatch, tmp_path / "home")
    for kind, log_model in (("spatial", "true"), ("element", "false")):
        overrides = (
            "logger=wandb",
            f"dropout={kind}",
            "logger.wandb.group=g",
            f"logger.wandb.log_model={log_model}",
        )
        train(make_config(*overrides, "callbacks.wandb_tracking.figures=false", output_dir=tmp_path / kind))
    runs = {r.config["dropout"]["kind"]: r for r in map(read_offline_run, offline_runs(tmp_path))}
    assert sorted(runs) == ["element", "spatial"] and runs["spatial"].run_id != runs["element"].run_id
    assert all(r.group == "g" and r.exit_code == 0 and "val/rmse" in r.summary for r in runs.values())
    assert [a for a in runs["spatial"].artifacts if a.startswith("model:")] == [
        f"model:model-{runs['spatial'].run_id}"
    ]
    assert not [a for a in runs["element"].artifacts if a.startswith("model:")]


def test_a_job_that_raises_finishes_its_run_as_failed(make_config, tmp_path: Path, monkeypatch) -> None:
    _wandb_env(monkeypatch, tmp_path / "home")
    crash = ("+callbacks.crash._target_=crash_callback.CrashAtEpoch", "+callbacks.crash.epoch=0")
    with pytest.raises(RuntimeError, match="simulated crash"):
        train(make_config("logger=wandb", *crash))
    import wandb

    assert wandb.run is None  # the next job of a sweep opens its own run
    (run,) = [read_offline_run(d) for d in offline_runs(tmp_path)]
    assert run.exit_code == 1 and "status" not in run.summary


def env_value(tmp_path: Path, key: str) -> str:
    """Offline mode, and W&B's own folders under tmp_path."""
    return "offline" if key == "WANDB_MODE" else str(tmp_path / key.lower())


def _run_app(tmp_path: Path, *args: str) -> subprocess.CompletedProcess:
    """`python train.py <args>` offline and without credentials."""
    keys = ("WANDB_MODE", "WANDB_CONFIG_DIR", "WANDB_CACHE_DIR", "WANDB_DATA_DIR")
    env = os.environ | {"OMP_NUM_THREADS": "1"} | {k: env_value(tmp_path, k) for k in keys}
    env.pop("WANDB_API_KEY", None)
    proc = subprocess.run(
        [sys.executable, "train.py", *args], cwd=ROOT, env=env, capture_output=True, text=True, timeout=900
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    return proc


@pytest.mark.slow
def test_multirun_gives_one_run_per_job_in_one_group(tmp_path: Path) -> None:
    sweep = tmp_path / "sweep"
    proc = _run_app(
        tmp_path, "-m", "dropout=spatial,element", "logger=wandb", *TINY, *WORLD, f"hydra.sweep.dir={sweep}"
    )
    runs = {d.parents[1].name: read_offline_run(d) for d in offline_runs(sweep)}
    assert sorted(runs) == ["0", "1"]
    assert runs["0"].group == runs["1"].group == f"train-{tmp_path.name}_sweep"
    assert runs["0"].name.startswith("dropout=spatial") and runs["1"].name.startswith("dropout=element")
    for run in runs.values():
        assert {"train/loss", "val/rmse", "test/figures/reliability", "test/predictions"} <= run.logged_keys()
        assert run.exit_code == 0 and run.summary["status"] == "completed"
    assert "offline (set by WANDB_MODE)" in proc.stdout + proc.stderr
    # The documented upload command finds both runs of the sweep (dry run: nothing leaves the machine).
    paths = [str(p) for p in sorted(sweep.glob("*/wandb/offline-run-*"))]
    sync = subprocess.run(
        [str(Path(sys.executable).with_name("wandb")), "sync", "--dry-run", *paths],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert "Would sync 2 run(s)" in sync.stdout + sync.stderr
    # The sweep's comparison report becomes an analysis run of the same group.
    with pytest.MonkeyPatch.context() as mp:
        for key in ("WANDB_MODE", "WANDB_CONFIG_DIR", "WANDB_CACHE_DIR", "WANDB_DATA_DIR"):
            mp.setenv(key, env_value(tmp_path, key))
        assert analysis_main(["compare", str(sweep), "--wandb"]) == 0
    (analysis,) = [read_offline_run(d) for d in offline_runs(sweep / "report")]
    assert analysis.job_type == "analysis" and analysis.group == runs["0"].group
    assert any(k.startswith("tables/") for k in analysis.logged_keys())
    assert any(k.startswith("figures/") for k in analysis.logged_keys())


@pytest.mark.slow
def test_under_ddp_only_rank_zero_logs(tmp_path: Path) -> None:
    run_dir = tmp_path / "run"
    _run_app(tmp_path, "trainer=ddp_cpu", "logger=wandb", *TINY, f"hydra.run.dir={run_dir}")
    (only,) = offline_runs(tmp_path)
    run = read_offline_run(only)
    assert run.config["trainer"]["devices"] == 2 and run.exit_code == 0
    assert {"val/rmse", "test/predictions"} <= run.logged_keys() and run.summary["test/n"] == 16

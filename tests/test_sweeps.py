"""Named sweeps compose, failing jobs leave a record, and a small sweep runs end to end into a report."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from hydra.errors import ConfigCompositionException

from bayesdrive.apps.train import train
from bayesdrive.errors import ConfigError
from conftest import hydra_compose

ROOT = Path(__file__).resolve().parents[1]
TRAIN_SWEEPS = ("paper", "dropout_family", "keep_prob_grid")


def sweep_params(name: str, config: str = "train", *overrides: str) -> tuple[dict, dict]:
    cfg = hydra_compose(f"+sweep={name}", *overrides, config_name=config)
    return dict(cfg.hydra.sweeper.params), cfg


def combinations(params: dict) -> int:
    n = 1
    for value in params.values():
        value = str(value)
        n *= (
            len(range(*map(int, value[6:-1].split(","))))
            if value.startswith("range(")
            else len(value.split(","))
        )
    return n


@pytest.mark.parametrize(
    ("name", "jobs"), [("paper", 20), ("dropout_family", 25), ("keep_prob_grid", 90), ("methods", 25)]
)
def test_training_sweeps_compose_on_the_paper_settings(name: str, jobs: int) -> None:
    params, cfg = sweep_params(name)
    assert combinations(params) == jobs and str(cfg.hydra.mode) == "RunMode.MULTIRUN"
    assert cfg.mc.samples == 50 and cfg.dropout.warmup_steps > 0  # experiment=paper: the recipe, T = 50
    assert {k for k in params} >= {"seed"}


def test_paper_sweep_compares_spatial_and_element_over_ten_seeds() -> None:
    params, _ = sweep_params("paper")
    assert params == {"dropout": "spatial,element", "seed": "range(10)"}


def test_real_folds_sweep_tests_every_block_of_a_log_source_over_three_seeds() -> None:
    params, cfg = sweep_params("real_folds", "train", "data=udacity_ch2", "data.root=logs")
    folds = int(params["data.source.split.folds"])
    assert folds >= 3 and str(params["data.source.split.fold"]) == f"range({folds})"
    assert params["seed"] == "range(3)" and combinations(params) == 3 * folds
    assert cfg.data.source.split.by == "time" and cfg.trainer.max_epochs == 20  # the log source's own recipe


@pytest.mark.parametrize(("name", "key"), [("mc_samples", "mc.samples"), ("kappa", "human.noise_std")])
def test_evaluation_sweeps_belong_to_evaluate_not_to_training(name: str, key: str) -> None:
    params, cfg = sweep_params(name, config="evaluate")
    assert key in params and cfg.task_name == "evaluate"
    with pytest.raises(ConfigCompositionException, match="not in .TrainConfig"):  # no retraining by mistake
        sweep_params(name)


def test_a_job_that_raises_leaves_a_failed_record_and_re_raises(make_config, tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="batch_size"):
        train(make_config("data.batch_size=0"))
    record = json.loads((tmp_path / "metrics.json").read_text())
    assert record["status"] == "failed" and "batch_size" in record["error"] and "\n" not in record["error"]
    assert record["seed"] == 0 and record["dropout"] == "spatial" and "test" not in record


def test_a_config_error_is_recorded_and_raised(make_config, tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="dropout.keep_prob.conv"):
        train(make_config("dropout.keep_prob.conv=1.5"))
    assert json.loads((tmp_path / "metrics.json").read_text())["status"] == "failed"


def test_a_diverging_job_stops_with_status_diverged(make_config, tmp_path: Path) -> None:
    record = train(make_config("model.optimizer.lr=1e6", "data.batch_size=4", "trainer.max_epochs=3"))
    assert record["status"] == "diverged" and "non-finite training loss" in record["error"]
    assert record["convergence"]["epochs"] < 3 and record["test"] == {}
    assert "in epoch 1;" in record["error"]  # lr 1e6 blows up within the first steps
    assert json.loads((tmp_path / "metrics.json").read_text())["status"] == "diverged"


def _run(*args: str, cwd: Path = ROOT) -> subprocess.CompletedProcess:
    env = os.environ | {"OMP_NUM_THREADS": "1", "HYDRA_FULL_ERROR": "0"}
    return subprocess.run(
        [sys.executable, *args], cwd=cwd, env=env, capture_output=True, text=True, timeout=900
    )


def test_single_run_config_error_exits_non_zero(tmp_path: Path) -> None:
    out = _run("train.py", "debug=fast", "dropout.keep_prob.conv=1.5", f"hydra.run.dir={tmp_path}")
    assert out.returncode == 1
    assert out.stderr.strip().splitlines()[-1] == "error: dropout.keep_prob.conv must be in (0, 1], got 1.5"


@pytest.mark.slow
def test_sweep_with_failures_then_evaluate_then_compare(tmp_path: Path) -> None:
    tiny = ["debug=fast", "mc.precision=fp32"]
    paper = _run(
        "train.py",
        "-m",
        "+sweep=paper",
        "seed=0,1",
        *tiny,
        "callbacks=model_checkpoint",
        f"hydra.sweep.dir={tmp_path}/paper",
    )
    assert paper.returncode == 0, paper.stderr[-2000:]
    bad = _run(
        "train.py",
        "-m",
        *tiny,
        "data.batch_size=0,4",
        "model.optimizer.lr=1e6",
        "trainer.max_epochs=3",
        f"hydra.sweep.dir={tmp_path}/bad",
    )
    assert bad.returncode == 0, bad.stderr[-2000:]  # neither failure stopped the sweep
    statuses = [json.loads((tmp_path / "bad" / n / "metrics.json").read_text())["status"] for n in "01"]
    assert statuses == ["failed", "diverged"]

    ev = _run(
        "evaluate.py",
        "-m",
        "mc.samples=2,4",
        f"ckpt={tmp_path}/paper",
        "mc.block=2",
        "mc.t_grid=[1,2,4]",
        f"hydra.sweep.dir={tmp_path}/eval",
    )
    assert ev.returncode == 0, ev.stderr[-2000:]
    two, four = (json.loads((tmp_path / "eval" / n / "evaluation.json").read_text()) for n in "01")
    assert len(two["checkpoints"]) == len(four["checkpoints"]) == 4
    for a, b in zip(two["checkpoints"], four["checkpoints"], strict=True):
        assert a["checkpoint"] == b["checkpoint"] and b["t"]["grid"] == [1, 2, 4]
        assert a["t"]["metrics"]["rmse"][-1] == b["t"]["metrics"]["rmse"][1]  # T = 2 is a prefix of T = 4

    cmp = _run("-m", "bayesdrive.analysis", "compare", str(tmp_path))
    assert cmp.returncode == 0, cmp.stderr[-2000:]
    assert (
        "in 2 groups over dropout" in cmp.stdout and "1 failed" in cmp.stdout and "1 diverged" in cmp.stdout
    )
    report = tmp_path / "report"
    text = (report / "report.md").read_text()
    assert "spatial dropout converges faster" in text and "non-finite training loss" in text
    figures = {p.name for p in (report / "figures").iterdir()}
    assert {"loss_curves.png", "t_curve_rmse.png", "kappa_curve_rmse.png", "reliability.png"} <= figures

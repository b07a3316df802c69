"""End-to-end jobs through the real Hydra config and Lightning Trainer (tiny world)."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hydra.errors import ConfigCompositionException, InstantiationException

from bayesdrive.apps.train import train
from bayesdrive.errors import ConfigError
from conftest import hydra_compose

ROOT = Path(__file__).resolve().parents[2]
SECTIONS = ("status", "seed", "config_hash", "version", "dropout", "val", "test", "baselines", "convergence")


def test_job_writes_the_record_and_predictions(make_config, tmp_path: Path) -> None:
    record = train(make_config("trainer.max_epochs=2", "seed=3"))
    on_disk = json.loads((tmp_path / "metrics.json").read_text())
    assert on_disk == json.loads(json.dumps(record))
    assert list(on_disk)[:4] == ["status", "seed", "config_hash", "version"]
    assert all(k in on_disk for k in SECTIONS)
    assert on_disk["status"] == "completed" and on_disk["seed"] == 3
    assert on_disk["method"] == "mc_dropout" and on_disk["dropout"] == "spatial"
    for split in ("val", "test"):
        m = on_disk[split]
        assert m["n"] == 16 and m["rmse"] > 0 and m["nll"] is not None and 0 <= m["calibration_error"] <= 1
        pred = np.load(tmp_path / "predictions" / f"{split}.npz")
        assert on_disk["baselines"][split]["rmse_zero"] == pytest.approx(
            np.sqrt(np.mean(pred["target"] ** 2))
        )
        assert len(pred["mean"]) == 16 and np.all(pred["var"] > 0)
        assert np.sqrt(np.mean((pred["target"] - pred["mean"]) ** 2)) == pytest.approx(m["rmse"])
    conv = on_disk["convergence"]
    assert conv["epochs"] == 2 and len(conv["val_loss"]) == 2 and len(conv["train_loss"]) == 2
    assert 1 <= conv["epochs_to_converge"] <= 2
    assert len(on_disk["curves"]["val"]["reliability"]["observed"]) == 20


def test_the_test_pass_gets_conformal_intervals_calibrated_on_validation(make_config, tmp_path: Path) -> None:
    """metrics.json `conformal.test`, the per-frame half-widths and hits in predictions/test.npz, the
    figure, and the numbers in the CSV logger; a window the test drive cannot hold stops before training."""
    record = train(make_config("conformal=pid", "conformal.window_s=2", "logger=csv"))
    section = record["conformal"]["test"]
    assert section["kind"] == "pid" and section["score"] == "normalized" and section["n"] == 16
    pred = np.load(tmp_path / "predictions" / "test.npz")
    for level in ("68", "95"):
        held = pred[f"conformal_held_{level}"]
        assert section[f"coverage_{level}"] == pytest.approx(held.mean())
        assert np.array_equal(
            held, np.abs(pred["target"] - pred["mean"]) <= pred[f"conformal_half_width_{level}"]
        )
    assert section["mc_coverage_95"] == pytest.approx(record["test"]["coverage_95"])
    assert (tmp_path / "conformal_test.png").is_file()
    logged = (next(tmp_path.rglob("metrics.csv"))).read_text().splitlines()[0].split(",")
    assert "conformal/test/coverage_95" in logged
    failed = tmp_path / "short"
    with pytest.raises(
        ConfigError, match="conformal.window_s=10 is longer than the longest stretch of split test"
    ):
        train(make_config("conformal=aci", output_dir=failed))
    assert not (failed / "checkpoints").exists()


def test_same_seed_same_numbers_other_seed_other_numbers(make_config, tmp_path: Path) -> None:
    a = train(make_config("seed=1", output_dir=tmp_path / "a"))
    b = train(make_config("seed=1", output_dir=tmp_path / "b"))
    c = train(make_config("seed=2", output_dir=tmp_path / "c"))
    assert a["val"] == b["val"] and a["test"] == b["test"] and a["convergence"] == b["convergence"]
    assert a["config_hash"] == c["config_hash"]  # the seed is not part of the setting
    assert a["val"]["rmse"] != c["val"]["rmse"]


def test_deterministic_baseline_reports_null_uncertainty(make_config) -> None:
    record = train(make_config("dropout=none", "mc.samples=7"))
    assert record["status"] == "completed"
    assert record["val"]["rmse"] > 0 and record["val"]["sharpness"] == 0.0
    assert record["val"]["mue"] is None and record["val"]["nll"] is None


@pytest.mark.parametrize(
    ("overrides", "method"),
    [
        (("method=gaussian_head", "method.beta=2"), "gaussian_head"),  # refused while the method is built
        (("method=ensemble", "method.members=1"), "ensemble"),
        (("method._target_=bayesdrive.methods.NoSuchMethod",), None),  # names no class: still a record
    ],
)
def test_a_failed_job_records_its_method(make_config, tmp_path: Path, overrides, method) -> None:
    with pytest.raises((ConfigError, InstantiationException)):  # Hydra's: the class that is not there
        train(make_config(*overrides))
    failed = json.loads((tmp_path / "metrics.json").read_text())
    assert failed["status"] == "failed" and failed["method"] == method and failed["dropout"] == "spatial"


def test_fitted_tau_makes_the_deterministic_baseline_a_gaussian(make_config) -> None:
    record = train(make_config("dropout=none", "mc.recalibration=tau"))
    assert record["val"]["tau_inv"] > 0
    assert record["val"]["sharpness"] == pytest.approx(np.sqrt(record["val"]["tau_inv"]))
    assert record["test"]["nll"] is not None


def test_resumed_run_ends_with_the_same_metrics(make_config, tmp_path: Path) -> None:
    common = ("trainer.max_epochs=3", "callbacks=model_checkpoint", "seed=5")
    straight = train(make_config(*common, output_dir=tmp_path / "straight"))
    crash = ("+callbacks.crash._target_=crash_callback.CrashAtEpoch", "+callbacks.crash.epoch=2")
    with pytest.raises(RuntimeError, match="simulated crash"):
        train(make_config(*common, *crash, output_dir=tmp_path / "resumed"))
    last = tmp_path / "resumed" / "checkpoints" / "last.ckpt"
    assert last.exists()
    resumed = train(make_config(*common, f"ckpt_path={last}", output_dir=tmp_path / "resumed"))
    assert resumed["convergence"] == straight["convergence"]
    assert resumed["val"] == straight["val"] and resumed["test"] == straight["test"]


def _run(*args: str, cwd: Path = ROOT) -> subprocess.CompletedProcess:
    env = os.environ | {"OMP_NUM_THREADS": "1", "HYDRA_FULL_ERROR": "0"}
    return subprocess.run(
        [sys.executable, "train.py", *args], cwd=cwd, env=env, capture_output=True, text=True, timeout=600
    )


def test_multirun_writes_one_job_dir_per_setting(tmp_path: Path) -> None:
    sweep = tmp_path / "sweep"
    proc = _run(
        "-m", "debug=tiny", "mc.precision=fp32", "dropout=spatial,element", f"hydra.sweep.dir={sweep}"
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    records = sorted(sweep.glob("*/metrics.json"))
    assert len(records) == 2
    kinds = {json.loads(p.read_text())["dropout"] for p in records}
    assert kinds == {"spatial", "element"}
    assert all((p.parent / ".hydra" / "overrides.yaml").exists() for p in records)


@pytest.mark.parametrize(
    ("override", "named"),
    [
        ("dropout.keep_prob.conv=1.5", "dropout.keep_prob.conv"),
        ("dropout.keep_prob.fc=0", "dropout.keep_prob.fc"),
        ("dropout.kind=bogus", "dropout.kind"),
        ("mc.samples=0", "mc.samples"),
        ("mc.precision=fp8", "mc.precision"),
        ("mc.tau_inv=-1", "mc.tau_inv"),
    ],
)
def test_bad_config_values_fail_fast_naming_the_key(
    make_config, override: str, named: str, tmp_path: Path
) -> None:
    """In-process: train.py prints this message as its one line and exits 1 (tests/test_sweeps.py runs it)."""
    with pytest.raises(ConfigError, match=f"^{re.escape(named)} ") as err:
        train(make_config(override))
    assert "\n" not in str(err.value)
    failed = json.loads((tmp_path / "metrics.json").read_text())  # a record of the failure, not a result
    assert failed["status"] == "failed" and named in failed["error"] and "val" not in failed


def test_a_value_of_the_wrong_type_is_refused_by_the_app_naming_the_key(tmp_path: Path) -> None:
    """Hydra's own path: the schema refuses the override while composing, before any job."""
    with pytest.raises(ConfigCompositionException, match="mc.samples=many"):
        hydra_compose("mc.samples=many")
    proc = _run("debug=tiny", "mc.samples=many", f"hydra.run.dir={tmp_path}")
    assert proc.returncode != 0 and "mc.samples" in proc.stderr
    assert not (tmp_path / "metrics.json").exists()

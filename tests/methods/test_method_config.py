"""The `method` group: every option composes and trains through the one pipeline; bad values are one line."""

import json
from pathlib import Path

import numpy as np
import pytest

from bayesdrive.apps.train import train
from bayesdrive.config import validate
from bayesdrive.errors import ConfigError
from bayesdrive.metrics.registry import SUMMARY

ROOT = Path(__file__).resolve().parents[2]
METHODS = ("mc_dropout", "gaussian_head", "evidential", "mixture", "ensemble")
EXTRA = {"ensemble": ("method.members=2",)}
SPLIT = ("gaussian_head", "evidential", "mixture")  # methods with aleatoric and epistemic parts


def test_default_method_is_mc_dropout(make_config) -> None:
    cfg = make_config()
    assert cfg.method._target_ == "bayesdrive.methods.MCDropout"
    assert cfg.model.method == cfg.method


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        (("method=ensemble", "method.members=1"), r"method.members must be >= 2"),
        (("method=mixture", "method.components=0"), r"method.components must be >= 1"),
        (("method=evidential", "method.lam=0"), r"method.lam must be > 0"),
        (("method=gaussian_head", "method.beta=2"), r"method.beta must be in \[0, 1\]"),
    ],
)
def test_bad_method_values_name_the_key(make_config, overrides, message) -> None:
    with pytest.raises(ConfigError, match=message):
        validate(make_config(*overrides))


def test_bad_method_value_is_one_line_from_the_app(make_config, tmp_path: Path) -> None:
    """In-process: train.py prints `error: <this message>` as its last line (tests/test_sweeps.py runs it)."""
    with pytest.raises(ConfigError, match=r"^method.components must be >= 1, got 0$"):
        train(make_config("method=mixture", "method.components=0"))
    failed = json.loads((tmp_path / "metrics.json").read_text())
    assert failed["status"] == "failed" and "val" not in failed


@pytest.mark.parametrize("method", METHODS)
def test_every_method_trains_and_reports_the_same_metrics(make_config, tmp_path: Path, method: str) -> None:
    record = train(make_config(f"method={method}", *EXTRA.get(method, ())))
    test = record["test"]
    assert record["status"] == "completed" and test["n"] > 0
    assert set(SUMMARY) <= set(test) and test["rmse"] > 0
    parts = {"aleatoric_var", "epistemic_var"} & set(test)
    assert parts == ({"aleatoric_var", "epistemic_var"} if method in SPLIT else set())
    assert all(test[p] > 0 for p in parts)
    assert record["timing"]["fit_s"] > 0 and record["timing"]["test_frames_per_s"] > 0
    saved = np.load(tmp_path / "predictions" / "test.npz")
    assert parts <= set(saved.files) and len(saved["mean"]) == test["n"]


@pytest.mark.parametrize("method", ["mixture", "ensemble"])
def test_same_seed_same_numbers(make_config, tmp_path: Path, method: str) -> None:
    runs = [
        train(make_config(f"method={method}", *EXTRA.get(method, ()), output_dir=tmp_path / str(i)))
        for i in range(2)
    ]
    assert runs[0]["test"] == runs[1]["test"] and runs[0]["convergence"] == runs[1]["convergence"]
    for split in ("val", "test"):
        a, b = (np.load(tmp_path / str(i) / "predictions" / f"{split}.npz") for i in range(2))
        assert all(np.array_equal(a[k], b[k]) for k in a.files)


# The default world and recipe: every method learns to steer (measured ratios of test RMSE
# to predicting zero, seed 0, in docs/METHODS.md).
LEARN = ("mc.samples=10", "callbacks=none", "logger=none")


@pytest.mark.slow
@pytest.mark.parametrize("method", METHODS)
def test_every_method_beats_predicting_zero(make_config, method: str) -> None:
    record = train(make_config(*LEARN, f"method={method}", *EXTRA.get(method, ()), tiny=False))
    for split in ("val", "test"):
        assert record[split]["rmse"] < record["baselines"][split]["rmse_zero"]

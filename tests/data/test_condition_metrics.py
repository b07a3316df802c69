"""Metrics per condition tag, and the variance AUROC on held-out conditions."""

import json

import numpy as np
import pytest

from bayesdrive.apps.train import train
from bayesdrive.metrics import split_metrics
from bayesdrive.metrics.conditions import auroc, condition_metrics, metric_names, ood_summary


def test_auroc_known_values() -> None:
    assert auroc(np.array([0.1, 0.2, 0.8, 0.9]), np.array([0, 0, 1, 1])) == 1.0
    assert auroc(np.array([0.9, 0.8, 0.2, 0.1]), np.array([0, 0, 1, 1])) == 0.0
    assert auroc(np.array([0.5, 0.5, 0.5, 0.5]), np.array([0, 1, 0, 1])) == 0.5
    assert auroc(np.array([0.1, 0.4, 0.35, 0.8]), np.array([0, 0, 1, 1])) == 0.75
    assert auroc(np.array([1.0, 2.0]), np.array([0, 0])) is None


def test_condition_metrics_are_split_metrics_of_the_subset() -> None:
    rng = np.random.default_rng(0)
    n = 50
    arrays = {
        "index": np.arange(10, 10 + n),
        "target": rng.normal(0, 0.01, n),
        "mean": rng.normal(0, 0.01, n),
        "var": rng.uniform(1e-5, 1e-4, n),
    }
    tags = {"time": np.array(["day", "night"] * 40), "camera": np.array(["center"] * 80)}
    out = condition_metrics(arrays, tags)
    night = tags["time"][arrays["index"]] == "night"
    expected = split_metrics(arrays["target"][night], arrays["mean"][night], arrays["var"][night])
    assert out["night"]["rmse"] == pytest.approx(expected["rmse"])
    assert out["night"]["n"] == int(night.sum()) and out["center"]["n"] == n


def test_names_repeat_only_when_values_collide() -> None:
    names = metric_names({"a": np.array(["x", "y"]), "b": np.array(["x", "z"])})
    assert names == {("a", "x"): "a_x", ("a", "y"): "y", ("b", "x"): "b_x", ("b", "z"): "z"}


def test_ood_summary_compares_variance_in_and_out() -> None:
    heldout = np.array([False] * 5 + [True] * 5)
    arrays = {
        "index": np.arange(10),
        "target": np.zeros(10),
        "mean": np.zeros(10),
        "var": np.array([1, 2, 3, 4, 5, 6, 7, 8, 9, 10.0]),
    }
    s = ood_summary(arrays, heldout)
    assert s["auroc_var"] == 1.0 and s["n_out"] == 5 and s["var_out"] == 8.0 and s["var_in"] == 3.0


def test_holdout_run_reports_conditions_and_ood(make_config, tmp_path) -> None:
    cfg = make_config(
        "data=synthetic_conditions",
        "data.holdout={time: [night]}",
        "data.source.conditions.time={day: 0.6, night: 0.4}",
        output_dir=tmp_path,
    )
    record = train(cfg)
    written = json.loads((tmp_path / "metrics.json").read_text())
    assert written["ood"]["holdout"] == {"time": ["night"]}
    assert written["ood"]["n_out"] > 0 and written["ood"]["n_in"] > 0
    assert 0.0 <= written["ood"]["auroc_var"] <= 1.0
    assert "night" not in written["conditions"]["val"]  # no night frame left in val
    assert written["conditions"]["test"]["night"]["n"] == written["ood"]["n_out"]
    summary = json.loads((tmp_path / "data" / "summary.json").read_text())
    assert "night" not in summary["conditions"]["time"]["train"]
    hist = json.loads((tmp_path / "data" / "label_histogram.json").read_text())
    assert sum(hist["train"]["counts"]) == summary["frames"]["train"]
    assert (tmp_path / "data" / "label_histogram.png").stat().st_size > 0
    assert record["data"]["frames"] == summary["frames"]

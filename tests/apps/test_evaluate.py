"""Evaluation from checkpoints: T prefixes of one seeded draw, the sample cache, kappa offline."""

from __future__ import annotations

import csv
import json
import logging
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch
from omegaconf import DictConfig

from bayesdrive import figures
from bayesdrive.apps import evaluate as evaluation
from bayesdrive.apps.evaluate import draws, outputs
from bayesdrive.errors import ConfigError
from bayesdrive.mc.sampling import resolve_precision
from bayesdrive.metrics.registry import T_CURVE
from bayesdrive.models.checkpoints import find_checkpoints
from conftest import compose_config


@pytest.fixture
def job(trained_job: Path) -> Path:
    """The session's tiny trained job (tests/conftest.py): read only."""
    return trained_job


def eval_config(tmp_path: Path, ckpt: Path, *overrides: str) -> DictConfig:
    return compose_config(
        [f"ckpt={ckpt}", "mc.t_grid=[1,2,3,5,12]", "mc.block=4", *overrides], tmp_path, config_name="evaluate"
    )


def test_t_prefixes_equal_separate_evaluations(job: Path, tmp_path: Path) -> None:
    one_pass = evaluation.evaluate(eval_config(tmp_path, job, "mc.samples=12", "mc.cache=false"))
    (big,) = one_pass["checkpoints"]
    assert big["t"]["grid"] == [1, 2, 3, 5, 12] and big["samples_drawn"] == 12
    for t in (2, 5):
        separate = evaluation.evaluate(eval_config(tmp_path, job, f"mc.samples={t}", "mc.cache=false"))
        (small,) = separate["checkpoints"]
        assert small["t"]["grid"][-1] == t
        i = big["t"]["grid"].index(t)
        assert {k: v[-1] for k, v in small["t"]["metrics"].items()} == {
            k: v[i] for k, v in big["t"]["metrics"].items()
        }
    rmse = big["t"]["metrics"]["rmse"]
    assert len(set(rmse)) > 1  # the T curve is a curve: more samples move the mean
    assert big["t"]["metrics"]["nll"][0] is None  # one sample: no variance, no NLL


def test_the_cache_is_reused_and_extended(job: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # a cache of its own: other tests may have drawn the shared job into the session's
    monkeypatch.setenv("BAYESDRIVE_CACHE", str(tmp_path / "cache"))
    calls: list[range] = []
    real = draws.draw_blocks
    monkeypatch.setattr(
        draws, "draw_blocks", lambda m, l, blocks, *a: calls.append(blocks) or real(m, l, blocks, *a)
    )
    fresh = evaluation.evaluate(eval_config(tmp_path, job, "mc.samples=5", "mc.cache=false"))
    first = evaluation.evaluate(eval_config(tmp_path, job, "mc.samples=5"))
    again = evaluation.evaluate(eval_config(tmp_path, job, "mc.samples=8"))  # 2 blocks of 4 are cached
    more = evaluation.evaluate(eval_config(tmp_path, job, "mc.samples=12"))
    assert calls == [range(0, 2), range(0, 2), range(2, 3)]
    assert fresh["checkpoints"][0]["t"] == first["checkpoints"][0]["t"]
    i = more["checkpoints"][0]["t"]["grid"].index(5)
    assert (
        more["checkpoints"][0]["t"]["metrics"]["rmse"][i]
        == first["checkpoints"][0]["t"]["metrics"]["rmse"][-1]
    )
    assert again["checkpoints"][0]["samples_drawn"] == 8 and more["checkpoints"][0]["samples_drawn"] == 12
    other_seed = evaluation.evaluate(eval_config(tmp_path, job, "mc.samples=5", "seed=1"))
    assert other_seed["checkpoints"][0]["t"] != first["checkpoints"][0]["t"] and len(calls) == 4
    # the key holds the algorithm that runs: auto is factored on spatial dropout, batched is another draw
    evaluation.evaluate(eval_config(tmp_path, job, "mc.samples=5", "mc.algorithm=factored"))
    assert len(calls) == 4
    evaluation.evaluate(eval_config(tmp_path, job, "mc.samples=5", "mc.algorithm=batched"))
    assert len(calls) == 5
    # and the precision that runs: auto is the draw of what it resolves to on this machine
    resolved = "fp32" if resolve_precision("auto", torch.device("cpu")) is None else "bf16"
    evaluation.evaluate(eval_config(tmp_path, job, "mc.samples=5", f"mc.precision={resolved}"))
    drawn = len(calls)
    auto = evaluation.evaluate(eval_config(tmp_path, job, "mc.samples=5", "mc.precision=auto"))
    assert len(calls) == drawn and auto["checkpoints"][0]["sampler"]["precision"] == resolved


def test_one_data_module_and_a_progress_line_for_the_draw(
    job: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture
) -> None:
    """The checkpoint's data is read once, not per stage; the draw logs its count and rate (the lines
    reach Hydra's evaluate.log when the output is no terminal)."""
    built: list[dict[str, Any]] = []
    real = evaluation.build_datamodule
    monkeypatch.setattr(evaluation, "build_datamodule", lambda data: built.append(data) or real(data))
    with caplog.at_level(logging.INFO, logger=draws.log.name):
        record = evaluation.evaluate(eval_config(tmp_path, job, "mc.samples=5", "mc.cache=false"))
    assert len(built) == 1
    assert record["checkpoints"][0]["sampler"] == {
        "block": 4,
        "chunk": 512,
        "precision": "fp32",
        "channels_last": False,
        "algorithm": "factored",
    }
    n = len(record["checkpoints"][0]["frames"]["index"])
    lines = [r.getMessage() for r in caplog.records if r.name == draws.log.name]
    assert lines[-1].startswith(f"MC draw of test, passes 0-8: {n}/{n} frames, ") and "frames/s" in lines[-1]


def test_kappa_curve_runs_from_network_to_human(job: Path, tmp_path: Path) -> None:
    kappas = "kappa=[0,0.3,30,1e9]"  # unitless: Var in units of label_scale^2
    ideal = evaluation.evaluate(eval_config(tmp_path, job, kappas, "human.noise_std=0", "human.reaction_s=0"))
    k = ideal["checkpoints"][0]["kappa"]
    assert k["human_share"][0] == 0 and k["rmse"][0] == pytest.approx(k["rmse_network"])
    assert k["rmse_human"] == 0 and k["human_share"] == sorted(k["human_share"])
    assert k["human_share"][-1] == pytest.approx(1.0) and k["rmse"][-1] == pytest.approx(0.0, abs=1e-12)
    assert k["rmse"] == sorted(k["rmse"], reverse=True)  # an ideal human only helps
    noisy = evaluation.evaluate(
        eval_config(tmp_path, job, kappas, "human.noise_std=0.01", "human.reaction_s=0")
    )
    assert noisy["checkpoints"][0]["kappa"]["rmse_human"] == pytest.approx(0.01, rel=0.5)


def test_outputs_and_checkpoint_discovery(job: Path, tmp_path: Path) -> None:
    assert find_checkpoints(job) == [Path(json.loads((job / "metrics.json").read_text())["checkpoint"])]
    assert find_checkpoints(job.parent) == find_checkpoints(job)  # a "sweep" of one
    record = evaluation.evaluate(eval_config(tmp_path, job, "mc.samples=5"))
    assert record["checkpoints"][0]["job_dir"] == str(job.resolve())
    evaluation.write_outputs(record, tmp_path / "out")
    names = {p.name for p in (tmp_path / "out").iterdir()}
    assert {
        "evaluation.json",
        "t_curve.csv",
        "kappa_curve.csv",
        "t_curve_rmse.png",
        "kappa_curve_rmse.png",
    } <= names
    with open(tmp_path / "out" / "t_curve.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 4  # T in [1, 2, 3, 5]
    assert rows[-1]["method"] == "mc_dropout"
    assert math.isclose(float(rows[-1]["rmse"]), record["checkpoints"][0]["t"]["metrics"]["rmse"][-1])


def _entry(method: str, dropout: str, seed: int, rmse: list[float]) -> dict[str, Any]:
    """A checkpoint entry of evaluation.json with the keys write_outputs reads."""
    grid = [1, 2, 4]
    return {
        "checkpoint": f"/jobs/{method}/{seed}/last.ckpt",
        "method": method,
        "dropout": dropout,
        "run_seed": seed,
        "t": {"grid": grid, "metrics": {m: rmse if m == "rmse" else [None, 0.5, 0.4] for m in T_CURVE}},
        "kappa": {"kappa": [0.0, 1.0], "rmse": [0.3, 0.2], "human_share": [0.0, 0.5]},
    }


def test_a_methods_sweep_draws_one_curve_per_method(tmp_path: Path) -> None:
    entries = [
        _entry("mc_dropout", "spatial", 0, [0.5, 0.4, 0.3]),
        _entry("gaussian_head", "spatial", 0, [0.9, 0.8, 0.7]),
        _entry("mc_dropout", "spatial", 1, [0.6, 0.4, 0.3]),
    ]
    groups = outputs.curve_groups(entries)
    assert list(groups) == ["mc_dropout, spatial", "gaussian_head, spatial"]
    assert [len(g) for g in groups.values()] == [2, 1]  # seeds pool, methods do not
    fig = figures.evaluation_curves(groups)[("t", "rmse")]
    assert [t.get_text() for t in fig.axes[0].get_legend().get_texts()] == list(groups)
    means = [line.get_ydata() for line in fig.axes[0].get_lines()]
    np.testing.assert_allclose(means, [[0.55, 0.4, 0.3], [0.9, 0.8, 0.7]])

    outputs.write_outputs({"split": "test", "checkpoints": entries}, tmp_path)
    for name in ("t_curve.csv", "kappa_curve.csv"):
        with open(tmp_path / name, newline="") as f:
            rows = list(csv.DictReader(f))
        assert list(rows[0])[:4] == ["checkpoint", "method", "dropout", "run_seed"]
        assert [r["method"] for r in rows].count("gaussian_head") == len(rows) // 3


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("split=train", "split must be val, test or all"),
        ("mc.samples=0", "mc.samples must be >= 1"),
        ("kappa=[1,-2]", "kappa must be a list of values >= 0"),
    ],
)
def test_bad_settings_name_the_key(job: Path, tmp_path: Path, override: str, message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        evaluation.evaluate(eval_config(tmp_path, job, override))


def test_missing_checkpoint_is_one_line_error(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="ckpt: no checkpoint file or directory at"):
        evaluation.evaluate(eval_config(tmp_path, tmp_path / "nope.ckpt"))
    (tmp_path / "empty").mkdir()
    with pytest.raises(ConfigError, match="ckpt: no checkpoint under"):
        find_checkpoints(tmp_path / "empty")
    assert not np.any([p.suffix == ".json" for p in tmp_path.rglob("*")])


def test_conformal_intervals_of_a_checkpoint_along_its_test_drive(job: Path, tmp_path: Path) -> None:
    """Calibrated on the validation predictions the checkpoint keeps; the per-frame file adds up to the
    summary, and the static split interval held beside it is the tracker's own at step 0 (none moves)."""
    ckpt = find_checkpoints(job)[0]
    val = np.load(job / "predictions" / "val.npz")
    stored = torch.load(ckpt, weights_only=True)["bayesdrive"]["calibration"]
    order = np.argsort(val["index"])
    for key in ("target", "mean", "var"):
        assert np.array_equal(np.sort(stored[key].numpy()), np.sort(val[key][order]))
    record = evaluation.evaluate(
        eval_config(tmp_path, job, "mc.samples=5", "conformal=aci", "conformal.window_s=2")
    )
    entry = record["checkpoints"][0]
    evaluation.write_outputs(record, tmp_path / "out")
    frames = np.load(tmp_path / "out" / json.loads((tmp_path / "out" / "evaluation.json").read_text())[
        "checkpoints"][0]["predictions"])  # fmt: skip
    assert (tmp_path / "out" / "conformal_0.png").is_file()
    held, width = frames["conformal_held_95"], frames["conformal_half_width_95"]
    assert entry["conformal"]["coverage_95"] == pytest.approx(held.mean())
    assert entry["conformal"]["n"] == len(held) == len(frames["target"])
    bounded = np.isfinite(width)
    assert np.array_equal(held[bounded], np.abs(frames["target"] - frames["mean"])[bounded] <= width[bounded])
    assert entry["conformal"]["mc_coverage_95"] == pytest.approx(entry["t"]["metrics"]["coverage_95"][-1])


def test_a_checkpoint_without_validation_predictions_is_refused_for_conformal(
    job: Path, tmp_path: Path
) -> None:
    state = torch.load(find_checkpoints(job)[0], weights_only=True)
    del state["bayesdrive"]["calibration"]
    old = tmp_path / "old.ckpt"
    torch.save(state, old)
    with pytest.raises(ConfigError, match="holds no validation predictions to calibrate conformal"):
        evaluation.evaluate(
            eval_config(tmp_path, old, "mc.samples=2", "conformal=split", "conformal.window_s=2")
        )
    assert (
        evaluation.evaluate(eval_config(tmp_path, old, "mc.samples=2"))["checkpoints"][0]["conformal"] is None
    )

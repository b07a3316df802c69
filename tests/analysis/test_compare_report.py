"""Comparisons of planted sweeps: a planted difference is found, identical groups are not, failures are
listed and left out, and the report folder has every part."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
from planted import plant_sweep, write_job

from bayesdrive.analysis.__main__ import main
from bayesdrive.analysis.claims import Claim
from bayesdrive.analysis.compare import compare
from bayesdrive.errors import ConfigError

FAST = Claim(
    "spatial converges faster",
    "convergence/epochs_to_converge",
    "lower",
    {"dropout": "spatial"},
    {"dropout": "element"},
)
ACCURATE = Claim(
    "spatial is more accurate", "test/rmse", "lower", {"dropout": "spatial"}, {"dropout": "element"}
)


def _normal(mean: float, sd: float, n: int, seed: int) -> np.ndarray:
    return np.random.default_rng(seed).normal(mean, sd, n)


def test_planted_difference_is_supported_and_identical_groups_are_not(tmp_path: Path) -> None:
    same = _normal(0.02, 0.002, 10, 5)
    plant_sweep(
        tmp_path,
        {
            "spatial": {"convergence/epochs_to_converge": _normal(7.1, 0.8, 10, 1), "test/rmse": same},
            "element": {"convergence/epochs_to_converge": _normal(9.4, 1.1, 10, 2), "test/rmse": same[::-1]},
        },
    )
    comp = compare(
        [tmp_path], metrics=["convergence/epochs_to_converge", "test/rmse"], claims=[FAST, ACCURATE]
    )
    assert list(comp.groups) == ["dropout=spatial", "dropout=element"]
    assert comp.summary[("dropout=spatial", "convergence/epochs_to_converge")]["n"] == 10
    fast, accurate = comp.verdicts
    assert fast["verdict"] == "supported" and fast["p_holm"] < 0.001
    assert "epochs_to_converge" in fast["text"] and "n = 10 vs 10" in fast["text"]
    assert accurate["verdict"] == "not supported by these data" and accurate["p_holm"] == pytest.approx(1.0)
    rmse = next(t for t in comp.tests if t["metric"] == "test/rmse")
    assert rmse["p_a_less_b"] == 0.5 and rmse["welch_p"] == pytest.approx(1.0)


def test_the_wrong_way_round_is_contradicted(tmp_path: Path) -> None:
    plant_sweep(
        tmp_path,
        {
            "spatial": {"convergence/epochs_to_converge": _normal(12.0, 0.5, 6, 1)},
            "element": {"convergence/epochs_to_converge": _normal(6.0, 0.5, 6, 2)},
        },
    )
    (verdict,) = compare([tmp_path], metrics=[], claims=[FAST]).verdicts
    assert verdict["verdict"] == "contradicted"


def test_holm_covers_every_test_in_the_report(tmp_path: Path) -> None:
    plant_sweep(
        tmp_path,
        {
            "spatial": {"test/rmse": _normal(1.0, 0.1, 5, 1), "test/nll": _normal(1.0, 0.1, 5, 3)},
            "element": {"test/rmse": _normal(1.2, 0.1, 5, 2), "test/nll": _normal(1.0, 0.1, 5, 4)},
            "gaussian": {"test/rmse": _normal(1.1, 0.1, 5, 5), "test/nll": _normal(1.0, 0.1, 5, 6)},
        },
    )
    comp = compare([tmp_path], metrics=["test/rmse", "test/nll"], claims=[])
    assert len(comp.tests) == 2 * 3  # metrics x pairs
    raw = sorted(t["welch_p"] for t in comp.tests)
    smallest = min(comp.tests, key=lambda t: t["welch_p"])
    assert smallest["welch_p_holm"] == pytest.approx(min(1.0, 6 * raw[0]))


def test_failed_jobs_are_listed_and_left_out(tmp_path: Path) -> None:
    plant_sweep(
        tmp_path, {"spatial": {"test/rmse": [1.0, 1.1, 1.2]}, "element": {"test/rmse": [2.0, 2.1, 2.2]}}
    )
    write_job(
        tmp_path / "6",
        ["dropout=spatial", "seed=3", "+sweep=paper"],
        status="diverged",
        seed=3,
        error="non-finite training loss in epoch 1; training stopped",
        test={"rmse": 99.0},
    )
    killed = tmp_path / "7" / ".hydra"
    killed.mkdir(parents=True)
    (killed / "overrides.yaml").write_text("- dropout=element\n- seed=3\n- +sweep=paper\n")
    (killed / "config.yaml").write_text("task_name: train\n")
    comp = compare([tmp_path], metrics=["test/rmse"], claims=[])
    assert comp.summary[("dropout=spatial", "test/rmse")]["n"] == 3
    assert comp.summary[("dropout=spatial", "test/rmse")]["mean"] == pytest.approx(1.1)
    assert sorted(j.status for j in comp.excluded) == ["diverged", "missing"]
    out = tmp_path / "report"
    assert main(["compare", str(tmp_path), "--out", str(out), "--metrics", "test/rmse"]) == 0
    report = (out / "report.md").read_text()
    assert "diverged" in report and "non-finite training loss" in report and "missing" in report


def test_report_folder_has_tables_figures_stamp_and_html(
    tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    curves = {
        "reliability": {"expected": [0.25, 0.75], "observed": [0.3, 0.7]},
        "sparsification": {
            "fraction_removed": [0.0, 0.5],
            "rmse_by_uncertainty": [1.0, 0.8],
            "rmse_oracle": [1.0, 0.5],
        },
    }
    for num, (kind, seed) in enumerate([("spatial", 0), ("spatial", 1), ("element", 0), ("element", 1)]):
        folder = write_job(
            tmp_path / "sweep" / str(num),
            [f"dropout={kind}", f"seed={seed}"],
            seed=seed,
            test={"rmse": 1.0 + num},
            curves={"test": curves},
            convergence={
                "epochs_to_converge": 2 + num,
                "train_loss": [3.0, 2.0, 1.0],
                "val_loss": [3.5, 2.5, 1.5 + num],
            },
        )
        rng = np.random.default_rng(num)
        target = rng.normal(0, 0.01, 50)
        (folder / "predictions").mkdir()
        np.savez(
            folder / "predictions" / "test.npz",
            index=np.arange(50),
            target=target,
            mean=target * 0.9,
            var=np.full(50, 1e-5),
        )
    out = tmp_path / "sweep" / "report"
    assert main(["compare", str(tmp_path / "sweep")]) == 0
    printed = capsys.readouterr().out
    assert printed.startswith("Compared 4 jobs") and "in 2 groups over dropout" in printed
    figures = {p.name for p in (out / "figures").iterdir()}
    assert {
        "loss_curves.png",
        "reliability.png",
        "sparsification.png",
        "prediction_bands_0.png",
        "variance_1.png",
    } <= figures
    html = (out / "report.html").read_text()
    assert html.count("data:image/png;base64,") == len(figures) and 'src="figures/' not in html
    with open(out / "summary.csv") as f:
        rows = [r for r in csv.DictReader(f) if r["metric"] == "test/rmse"]
    assert {(r["dropout"], float(r["mean"]), int(r["n"])) for r in rows} == {
        ("spatial", 1.5, 2),
        ("element", 3.5, 2),
    }
    stamp = json.loads((out / "stamp.json").read_text())
    assert stamp["config_hashes"] == {"dropout=spatial": ["planted"], "dropout=element": ["planted"]}
    assert stamp["packages"]["numpy"] == np.__version__ and "git_commit" in stamp


def test_bad_input_is_one_line_error(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    assert main(["compare", str(tmp_path / "nowhere")]) == 2
    assert capsys.readouterr().err.strip() == f"error: sweep dir {tmp_path / 'nowhere'} does not exist"
    assert main(["compare", str(tmp_path)]) == 2
    assert not (tmp_path / "report").exists()
    with pytest.raises(ConfigError, match="no training jobs"):
        compare([tmp_path])


def test_shared_control_table_takes_the_kappa_of_lowest_mean_blended_rmse(tmp_path: Path) -> None:
    """Group spatial is best at kappa 10 (on average, though one checkpoint prefers 100), element at 100."""
    sweep = plant_sweep(
        tmp_path / "sweep", {"spatial": {"test/rmse": [1, 2]}, "element": {"test/rmse": [3, 4]}}
    )
    curves = {"0": [0.9, 0.5, 0.6], "1": [0.9, 0.7, 0.65], "2": [0.9, 0.8, 0.4], "3": [0.9, 0.8, 0.6]}
    checkpoints = [
        {
            "checkpoint": f"{sweep / job}/last.ckpt",
            "job_dir": str(sweep / job),
            "t": {"grid": [1, 50], "metrics": {m: [1.0, 0.9] for m in ("rmse", "nll", "calibration_error")}},
            "kappa": {
                "kappa": [0.0, 10.0, 100.0],
                "rmse": rmse,
                "human_share": [0.0, 0.2, 0.6],
                "rmse_network": 0.9,
                "rmse_human": 0.3,
            },
        }
        for job, rmse in curves.items()
    ]
    (sweep / "evaluate").mkdir()
    record = {"split": "test", "samples": 50, "checkpoints": checkpoints}
    (sweep / "evaluate" / "evaluation.json").write_text(json.dumps(record))
    assert main(["compare", str(sweep)]) == 0
    report = (sweep / "report" / "report.md").read_text()
    # at share 0.25, an eighth of the way from kappa 10 (0.2) to 100 (0.6): 0.5125, 0.69375 | 0.75, 0.775
    assert "| dropout=spatial | 2 | 10 | 0.6 +- 0.14 | 0.2 | 0.6031 +- 0.13 | 0.9 | 0.3 |" in report
    assert "| dropout=element | 2 | 100 | 0.5 +- 0.14 | 0.6 | 0.7625 +- 0.018 | 0.9 | 0.3 |" in report


def test_the_default_report_carries_the_conformal_columns_and_drops_absent_metrics(tmp_path: Path) -> None:
    """A sweep with `conformal=aci` answers which method's intervals hold: its metrics.json `conformal`
    sections become columns; a metric no job reports (here every MC-only one) is left out, not a NaN row."""
    coverage = {"spatial": [0.95, 0.96, 0.94], "element": [0.90, 0.91, 0.89]}
    for num, (kind, seed) in enumerate((k, s) for k in coverage for s in range(3)):
        conformal = {"test": {"coverage_95": coverage[kind][seed], "window_min_95": 0.8 + 0.01 * seed}}
        write_job(
            tmp_path / str(num),
            [f"dropout={kind}", f"seed={seed}"],
            seed=seed,
            test={"rmse": 0.02},
            conformal=conformal,
        )
    comp = compare([tmp_path], claims=[])
    cell = comp.summary[("dropout=element", "conformal/test/coverage_95")]
    assert cell["n"] == 3 and cell["mean"] == pytest.approx(0.90)
    assert comp.summary[("dropout=spatial", "conformal/test/window_min_95")]["mean"] == pytest.approx(0.81)
    reported = {metric for _, metric in comp.summary}
    assert "conformal/test/half_width_95" not in reported and "test/nll" not in reported
    assert "test/rmse" in reported

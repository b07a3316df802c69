"""The comparison report as an offline `analysis` run, and the W&B Report spec (no network)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from bayesdrive.figures import reliability_curve
from bayesdrive.tracking import log_report, offline_runs, read_offline_run, report_spec
from bayesdrive.tracking.report import build_report, csv_table, markdown_tables

MARKDOWN = """# Comparison

| dropout | rmse | n |
|:--|--:|--:|
| spatial | 0.012 | 5 |
| element | 0.015 | 5 |

Text between tables.

| metric | p |
|---|---|
| rmse | 0.03 |
"""


@pytest.fixture
def report_dir(tmp_path: Path) -> Path:
    folder = tmp_path / "report"
    (folder / "figures").mkdir(parents=True)
    (folder / "comparison.md").write_text(MARKDOWN)
    (folder / "groups.csv").write_text("dropout,rmse,seeds\nspatial,0.012,5\nelement,nan,5\n")
    (folder / "groups.md").write_text(
        "| dropout | rmse |\n|--|--|\n| spatial | 0.012 |\n"
    )  # renders groups.csv
    fig = reliability_curve({"expected": [0.1, 0.9], "observed": [0.2, 0.8]})
    fig.savefig(folder / "figures" / "reliability.png", dpi=40)
    return folder


def test_markdown_and_csv_tables_parse(report_dir: Path) -> None:
    tables = list(markdown_tables(MARKDOWN))
    assert tables[0] == (["dropout", "rmse", "n"], [["spatial", 0.012, 5], ["element", 0.015, 5]])
    assert tables[1] == (["metric", "p"], [["rmse", 0.03]])
    columns, rows = csv_table(report_dir / "groups.csv")
    assert (
        columns == ["dropout", "rmse", "seeds"]
        and rows[0] == ["spatial", 0.012, 5]
        and rows[1][1] != rows[1][1]
    )


def test_a_column_mixing_numbers_and_placeholders_stays_text() -> None:
    text = "| metric | Wilcoxon | n |\n|---|---|---|\n| rmse | - | 3 |\n| nll | 0.25 | 3 |\n"
    (columns, rows), *_ = markdown_tables(text)
    assert rows == [["rmse", "-", 3], ["nll", "0.25", 3]]  # one type per column, as a wandb Table needs


def test_an_escaped_pipe_is_text_not_a_border() -> None:
    text = "| metric | n |\n|---|---|\n| test Spearman of \\|error\\| and sigma | 3 |\n| rmse | |\n"
    (columns, rows), *_ = markdown_tables(text)
    assert rows == [["test Spearman of |error| and sigma", "3"], ["rmse", ""]]


def test_report_is_logged_as_an_analysis_run(report_dir: Path, monkeypatch, tmp_path: Path) -> None:
    monkeypatch.setenv("WANDB_MODE", "offline")
    for var in ("WANDB_CACHE_DIR", "WANDB_DATA_DIR", "WANDB_CONFIG_DIR"):
        monkeypatch.setenv(var, str(tmp_path / var.lower()))
    run_dir = log_report(report_dir, group="train-2026-12-14_19-00-00", project="bayesdrive")
    assert offline_runs(report_dir) == [run_dir] and run_dir.parent == report_dir / "wandb"
    run = read_offline_run(run_dir)
    assert (run.job_type, run.group, run.name) == (
        "analysis",
        "train-2026-12-14_19-00-00",
        "train-2026-12-14_19-00-00-report",
    )
    (row,) = [r for r in run.history if "figures/reliability" in r]
    assert row["figures/reliability"]["_type"] == "image-file"
    assert row["tables/comparison"]["nrows"] == 2 and row["tables/comparison_2"]["nrows"] == 1
    assert row["tables/groups"]["nrows"] == 2
    assert run.summary["tables"] == 3 and run.summary["figures"] == 1
    assert {"comparison.md", "groups.csv", "groups.md", "figures/reliability.png"} <= set(run.files)


def test_missing_report_folder_is_named(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match="nowhere"):
        log_report(tmp_path / "nowhere", group="g")


def test_report_spec_reads_in_the_report_order_and_targets_the_group() -> None:
    """The claims first (the analysis run's table), then the figures the verdicts rest on, then the rest."""
    spec = report_spec("bayesdrive", "lab", "train-2026-12-14_19-00-00", splits=("val",))
    assert spec["title"] == "bayesdrive: train-2026-12-14_19-00-00"
    sections = {s["heading"]: s for s in spec["sections"]}
    assert list(sections) == [
        "Claims",
        "Loss curves",
        "Variance against the label",
        "Metrics",
        "Uncertainty figures",
        "Predictions",
        "Comparison",
    ]
    assert sections["Claims"]["panels"] == [
        {"type": "table", "title": "claims and verdicts", "key": "tables/claims"}
    ]
    metrics = sections["Metrics"]["panels"]
    assert [(p["title"], p["metrics"]) for p in metrics][:2] == [
        ("validation RMSE (1/m)", ["val/rmse"]),
        ("validation NLL", ["val/nll"]),
    ]
    assert sections["Variance against the label"]["panels"][0]["keys"] == ["val/figures/variance"]
    media = sections["Uncertainty figures"]["panels"][0]["keys"]
    assert media == [f"val/figures/{f}" for f in ("prediction_bands", "reliability", "sparsification")]
    assert sections["Predictions"]["panels"] == [
        {"type": "table", "title": "val predictions", "key": "val/predictions"}
    ]
    runs, analysis = sections["Loss curves"]["runset"], sections["Claims"]["runset"]
    assert (
        "Group == 'train-2026-12-14_19-00-00'" in runs["filters"]
        and "JobType != 'analysis'" in runs["filters"]
    )
    assert "JobType == 'analysis'" in analysis["filters"]
    assert sections["Comparison"]["runset"] == analysis


def test_the_claims_table_of_a_comparison_folder_is_the_reports_first_table(tmp_path: Path) -> None:
    """What the Claims section shows: the report folder's claims.md, logged as `tables/claims`."""
    from bayesdrive.analysis.__main__ import main as analysis_main
    from bayesdrive.tracking.report import CLAIMS_TABLE, report_payload

    for num, (kind, seed, rmse) in enumerate(
        [("spatial", 0, 1.0), ("spatial", 1, 1.1), ("element", 0, 2.0), ("element", 1, 2.2)]
    ):
        job = tmp_path / str(num)
        (job / ".hydra").mkdir(parents=True)
        (job / ".hydra" / "overrides.yaml").write_text(f"- dropout={kind}\n- seed={seed}\n")
        (job / ".hydra" / "config.yaml").write_text("task_name: train\n")
        record = {"status": "completed", "seed": seed, "config_hash": "h", "test": {"rmse": rmse}}
        (job / "metrics.json").write_text(json.dumps(record))
    assert analysis_main(["compare", str(tmp_path), "--metrics", "test/rmse"]) == 0
    table = report_payload(tmp_path / "report")[CLAIMS_TABLE]
    (first, _), *_ = markdown_tables((tmp_path / "report" / "report.md").read_text())
    assert table.columns == first and first[0] == "claim" and first[-1] == "verdict"
    claims = [row[0] for row in table.data]
    assert "spatial dropout steers more accurately (test RMSE, 1/m, lower is better)" in claims


def test_report_builds_with_wandb_workspaces() -> None:
    wr = pytest.importorskip(
        "wandb_workspaces.reports.v2", reason="wandb-workspaces (the wandb extra) is optional"
    )
    from wandb_workspaces import expr

    spec = report_spec("bayesdrive", "lab", "g1")
    report = build_report(spec)
    assert isinstance(report, wr.Report) and (report.project, report.entity) == ("bayesdrive", "lab")
    grids = [b for b in report.blocks if isinstance(b, wr.PanelGrid)]
    assert len(grids) == len(spec["sections"])
    headings = [b.text for b in report.blocks if isinstance(b, wr.H2)]
    assert headings[:2] == ["Claims", "Loss curves"]
    assert grids[0].panels[0].table_name == "tables/claims"
    assert [type(p).__name__ for p in grids[1].panels] == ["LinePlot", "LinePlot"]
    assert grids[2].panels[0].media_keys == ["val/figures/variance"]
    assert sum(isinstance(p, wr.BarPlot) for p in grids[3].panels) == 14
    assert grids[4].panels[0].media_keys[0] == "val/figures/prediction_bands"
    assert grids[5].panels[1].table_name == "test/predictions"
    # The run-set filters are valid W&B filter expressions that select on the group.
    parsed = expr.expr_to_filters(grids[1].runsets[0].filters)
    assert "g1" in str(parsed) and "group" in str(parsed).lower()

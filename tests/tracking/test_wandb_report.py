"""The comparison report as an offline `analysis` run, and the W&B Report spec (no network)."""

from __future__ import annotations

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


def test_report_spec_targets_the_group() -> None:
    spec = report_spec("bayesdrive", "lab", "train-2026-12-14_19-00-00", splits=("val",))
    assert spec["title"] == "bayesdrive: train-2026-12-14_19-00-00"
    headings = [s["heading"] for s in spec["sections"]]
    assert headings == ["Loss curves", "Metrics", "Uncertainty figures", "Predictions", "Comparison"]
    metrics = spec["sections"][1]["panels"]
    assert [p["metrics"] for p in metrics][:2] == [["val/rmse"], ["val/nll"]]
    media = spec["sections"][2]["panels"][0]["keys"]
    assert media == [
        f"val/figures/{f}" for f in ("prediction_bands", "variance", "reliability", "sparsification")
    ]
    assert spec["sections"][3]["panels"] == [
        {"type": "table", "title": "val predictions", "key": "val/predictions"}
    ]
    runs, analysis = spec["sections"][0]["runset"], spec["sections"][4]["runset"]
    assert (
        "Group == 'train-2026-12-14_19-00-00'" in runs["filters"]
        and "JobType != 'analysis'" in runs["filters"]
    )
    assert "JobType == 'analysis'" in analysis["filters"]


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
    assert [type(p).__name__ for p in grids[0].panels] == ["LinePlot", "LinePlot"]
    assert sum(isinstance(p, wr.BarPlot) for p in grids[1].panels) == 14
    assert grids[2].panels[0].media_keys[0] == "val/figures/prediction_bands"
    assert grids[3].panels[1].table_name == "test/predictions"
    # The run-set filters are valid W&B filter expressions that select on the group.
    parsed = expr.expr_to_filters(grids[0].runsets[0].filters)
    assert "g1" in str(parsed) and "group" in str(parsed).lower()

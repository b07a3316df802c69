"""A sweep comparison in W&B: the report folder as an `analysis` run, and a W&B Report for the group.

`log_report` works offline (the run is written inside the report folder, for `wandb sync`). The W&B
Report is built from `report_spec`, plain data that is tested without a network; turning it into a
saved report needs the optional `wandb-workspaces` package and an online W&B. It reads in the order of
the comparison's report.html: the claims and their verdicts, the figures they rest on (loss curves,
variance against the label), then the evidence.
"""

from __future__ import annotations

import csv
import logging
import os
import re
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

from bayesdrive.metrics.registry import REPORT, label
from bayesdrive.tracking.wandb_logger import resolve_mode

log = logging.getLogger(__name__)

FIGURES = ("prediction_bands", "variance", "reliability", "sparsification")
VERDICT_FIGURES = ("variance",)  # a run's figures the verdicts rest on, shown before the rest
CLAIMS_TABLE = "tables/claims"  # the analysis run's claims table (the report folder's claims.md)


def _number(text: str) -> Any:
    try:
        return float(text) if any(c in text for c in ".eEn") else int(text)
    except ValueError:
        return text


def csv_table(path: Path) -> tuple[list[str], list[list[Any]]]:
    """Header and rows of a CSV file, numbers parsed."""
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    if not rows:
        return [], []
    return rows[0], _parsed(rows[1:])


def markdown_tables(text: str) -> Iterator[tuple[list[str], list[list[Any]]]]:
    """The pipe tables of a Markdown document, as (header, rows) with numbers parsed."""
    block: list[str] = []
    for line in [*text.splitlines(), ""]:
        if line.strip().startswith("|"):
            block.append(line.strip())
            continue
        if len(block) >= 2 and set(block[1].replace("|", "").strip()) <= set("-: "):
            cells = [_cells(row) for row in block]
            yield cells[0], _parsed(cells[2:])
        block = []


def _cells(row: str) -> list[str]:
    """The cells of a pipe-table row; an escaped pipe (`\\|`, as in "|error|") is text, not a border."""
    parts = re.split(r"(?<!\\)\|", row.strip())[1:]  # the row starts with a border
    if parts and not parts[-1].strip():
        parts = parts[:-1]  # and mostly ends with one
    return [c.strip().replace("\\|", "|") for c in parts]


def _parsed(rows: list[list[str]]) -> list[list[Any]]:
    """Numbers parsed, column by column: a column whose cells are not all numbers (a "-" for a missing
    p-value beside numbers) stays text, since a wandb Table column holds one type."""
    parsed = [[_number(c) for c in row] for row in rows]
    for j in range(max((len(r) for r in rows), default=0)):
        column = [r[j] for r in parsed if j < len(r)]
        if any(isinstance(v, str) for v in column) and any(not isinstance(v, str) for v in column):
            for raw, row in zip(rows, parsed, strict=True):
                if j < len(row):
                    row[j] = raw[j]
    return parsed


def _key(path: Path, root: Path) -> str:
    return path.relative_to(root).with_suffix("").as_posix()


def report_payload(report_dir: Path) -> dict[str, Any]:
    """A report folder as wandb objects: `tables/<name>` per CSV/Markdown table, `figures/<name>` per PNG.

    A Markdown file with a CSV of the same name is taken to render that CSV and is not logged twice.
    """
    import wandb

    payload: dict[str, Any] = {}
    for path in sorted(report_dir.rglob("*")):
        if "wandb" in path.relative_to(report_dir).parts or not path.is_file():
            continue
        key = _key(path, report_dir)
        if path.suffix == ".csv":
            columns, rows = csv_table(path)
            if columns:
                payload[f"tables/{key}"] = wandb.Table(columns=columns, data=rows)
        elif path.suffix == ".md" and not path.with_suffix(".csv").exists():
            for i, (columns, rows) in enumerate(markdown_tables(path.read_text())):
                payload[f"tables/{key}" + (f"_{i + 1}" if i else "")] = wandb.Table(
                    columns=columns, data=rows
                )
        elif path.suffix == ".png":
            payload[f"figures/{key.removeprefix('figures/')}"] = wandb.Image(str(path))
    return payload


def log_report(
    report_dir: str | os.PathLike,
    group: str,
    project: str = "bayesdrive",
    entity: str | None = None,
    name: str | None = None,
    mode: str | None = None,
    tags: Sequence[str] = (),
    build_report: bool = True,
) -> Path:
    """Log a comparison folder as a run (job_type `analysis`) of the sweep's group; returns its run folder.

    Tables and figures become wandb Tables and Images; every file is attached to the run. Online, a W&B
    Report for the group is also saved (needs `wandb-workspaces`, the `wandb` extra).
    """
    import wandb

    root = Path(report_dir)
    if not root.is_dir():
        raise FileNotFoundError(f"report folder {root} does not exist")
    resolved, reason = resolve_mode(mode)
    log.info("W&B: %s (%s); logging %s as an analysis run of group %s", resolved, reason, root, group)
    run = wandb.init(
        project=project,
        entity=entity,
        group=group,
        job_type="analysis",
        name=name or f"{group}-report",
        tags=list(tags),
        dir=str(root),
        mode=resolved,
        config={"report_dir": str(root.resolve())},
    )
    try:
        payload = report_payload(root)
        if payload:
            run.log(payload)
        for path in sorted(root.rglob("*")):
            if path.is_file() and "wandb" not in path.relative_to(root).parts:
                run.save(str(path), base_path=str(root), policy="now")
        run.summary.update(
            {
                "tables": sum(k.startswith("tables/") for k in payload),
                "figures": sum(k.startswith("figures/") for k in payload),
            }
        )
        run_dir = Path(run.settings.sync_dir) if resolved != "disabled" else root
        entity = entity or run.entity
    finally:
        run.finish()
    if resolved == "online" and build_report:
        publish_report(report_spec(project, entity or "", group, figures=FIGURES))
    return run_dir


def report_spec(
    project: str,
    entity: str,
    group: str,
    splits: Sequence[str] = ("val", "test"),
    metrics: Sequence[str] = REPORT,
    figures: Sequence[str] = FIGURES,
    title: str | None = None,
) -> dict[str, Any]:
    """The W&B Report of one sweep group as plain data: run sets, then sections of panels, headline first."""
    runs = {
        "name": group,
        "filters": f"Group == '{group}' and JobType != 'analysis'",
        "groupby": ["config.dropout.kind"],
    }
    analysis = {"name": f"{group} comparison", "filters": f"Group == '{group}' and JobType == 'analysis'"}
    first, rest = (
        [f for f in figures if f in VERDICT_FIGURES],
        [f for f in figures if f not in VERDICT_FIGURES],
    )
    return {
        "project": project,
        "entity": entity,
        "title": (title or f"bayesdrive: {group}")[:128],
        "description": f"Runs of group {group} by dropout kind (mean and standard error over seeds): the "
        "claims and their verdicts first, then the figures they rest on, then the evidence.",
        "sections": [
            {
                "heading": "Claims",
                "runset": analysis,
                "panels": [{"type": "table", "title": "claims and verdicts", "key": CLAIMS_TABLE}],
            },
            {
                "heading": "Loss curves",
                "runset": runs,
                "panels": [
                    {"type": "line", "title": name, "x": "epoch", "y": [key]}
                    for key, name in (("train/loss_epoch", "train loss"), ("val/loss", "validation loss"))
                ],
            },
            {
                "heading": "Variance against the label",
                "runset": runs,
                "panels": [
                    {
                        "type": "media",
                        "title": f"{split} variance",
                        "keys": [f"{split}/figures/{f}" for f in first],
                    }
                    for split in splits
                ],
            },
            {
                "heading": "Metrics",
                "runset": runs,
                "panels": [
                    {"type": "bar", "title": label(f"{split}/{m}"), "metrics": [f"{split}/{m}"]}
                    for split in splits
                    for m in metrics
                ],
            },
            {
                "heading": "Uncertainty figures",
                "runset": runs,
                "panels": [
                    {
                        "type": "media",
                        "title": f"{split} figures",
                        "keys": [f"{split}/figures/{f}" for f in rest],
                    }
                    for split in splits
                ],
            },
            {
                "heading": "Predictions",
                "runset": runs,
                "panels": [
                    {"type": "table", "title": f"{split} predictions", "key": f"{split}/predictions"}
                    for split in splits
                ],
            },
            {
                "heading": "Comparison",
                "runset": analysis,
                "panels": [{"type": "comparer", "title": "analysis runs"}],
            },
        ],
    }


def _panel(wr: Any, spec: dict[str, Any]) -> Any:
    kind = spec["type"]
    if kind == "line":
        return wr.LinePlot(
            title=spec["title"], x=spec["x"], y=spec["y"], groupby_aggfunc="mean", groupby_rangefunc="stderr"
        )
    if kind == "bar":
        return wr.BarPlot(
            title=spec["title"], metrics=spec["metrics"], groupby_aggfunc="mean", groupby_rangefunc="stderr"
        )
    if kind == "media":
        return wr.MediaBrowser(title=spec["title"], media_keys=spec["keys"])
    if kind == "table":
        return wr.WeavePanelSummaryTable(table_name=spec["key"])
    if kind == "comparer":
        return wr.RunComparer()
    raise ValueError(f"report panel type {kind!r} is not one of line, bar, media, table, comparer")


def build_report(spec: dict[str, Any]) -> Any:
    """The spec as a `wandb_workspaces` Report object (constructing it needs no network; saving does)."""
    try:
        import wandb_workspaces.reports.v2 as wr
    except ImportError as err:
        raise ImportError("W&B Reports need wandb-workspaces: pip install 'bayesdrive[wandb]'") from err
    blocks: list[Any] = [wr.P(spec["description"])]
    for section in spec["sections"]:
        rs = section["runset"]
        runset = wr.Runset(
            entity=spec["entity"],
            project=spec["project"],
            name=rs["name"],
            filters=rs["filters"],
            groupby=list(rs.get("groupby", [])),
        )
        blocks += [
            wr.H2(section["heading"]),
            wr.PanelGrid(runsets=[runset], panels=[_panel(wr, p) for p in section["panels"]]),
        ]
    return wr.Report(
        project=spec["project"],
        entity=spec["entity"],
        title=spec["title"],
        description=spec["description"],
        blocks=blocks,
    )


def publish_report(spec: dict[str, Any]) -> str | None:
    """Save the Report to W&B (online only); returns its URL, or None without wandb-workspaces."""
    try:
        report = build_report(spec)
    except ImportError as err:
        log.warning("W&B: no Report built: %s", err)
        return None
    report.save()
    log.info("W&B: report %s", report.url)
    return report.url

"""Console summary of one job's record."""

from __future__ import annotations

from typing import Any

from rich.console import Console
from rich.table import Table

from bayesdrive.metrics.registry import PARTS
from bayesdrive.metrics.registry import SUMMARY as SUMMARY_METRICS


def _fmt(value: Any) -> str:
    if value is None:
        return "null"
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


def print_summary(record: dict[str, Any], console: Console | None = None) -> None:
    console = console or Console()
    table = Table(
        title=f"bayesdrive: dropout={record.get('dropout')} seed={record['seed']} status={record['status']}"
    )
    table.add_column("metric")
    splits = [s for s in ("val", "test") if record.get(s)]
    for split in splits:
        table.add_column(split, justify="right")
    baselines = record.get("baselines", {})
    for key in SUMMARY_METRICS + tuple(k for k in PARTS if any(k in record[s] for s in splits)):
        table.add_row(key, *(_fmt(record[s].get(key)) for s in splits))
    for key in ("rmse_zero", "rmse_mean"):
        table.add_row(f"baseline {key}", *(_fmt(baselines.get(s, {}).get(key)) for s in splits))
    conv = record.get("convergence", {})
    for key in ("epochs_to_converge", "best_val_loss", "val_loss_auc"):
        table.add_row(key, _fmt(conv.get(key)), *([""] * (len(splits) - 1)))
    console.print(table)

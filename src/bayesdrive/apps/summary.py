"""Console summary of one job's record."""

from __future__ import annotations

from typing import Any

from rich.console import Console
from rich.table import Table

from bayesdrive.metrics.registry import BASELINES, CONFORMAL, CONVERGENCE, PARTS, SUMMARY


def _fmt(value: Any) -> str:
    if value is None:
        return "null"
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


def print_summary(record: dict[str, Any], console: Console | None = None) -> None:
    console = console or Console()
    title = (
        f"bayesdrive: method={record.get('method')} dropout={record.get('dropout')} "
        f"seed={record['seed']} status={record['status']}"
    )
    table = Table(title=title)
    table.add_column("metric")
    splits = [s for s in ("val", "test") if record.get(s)]
    for split in splits:
        table.add_column(split, justify="right")
    baselines = record.get("baselines", {})
    for key in SUMMARY + tuple(k for k in PARTS if any(k in record[s] for s in splits)):
        table.add_row(key, *(_fmt(record[s].get(key)) for s in splits))
    for key in BASELINES:
        table.add_row(f"baseline {key}", *(_fmt(baselines.get(s, {}).get(key)) for s in splits))
    conformal = record.get("conformal", {})
    for key in CONFORMAL if conformal else ():
        table.add_row(f"conformal {key}", *(_fmt(conformal.get(s, {}).get(key, "")) for s in splits))
    conv = record.get("convergence", {})
    for key in CONVERGENCE:
        table.add_row(key, _fmt(conv.get(key)), *([""] * (len(splits) - 1)))
    console.print(table)

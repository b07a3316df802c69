"""evaluate.py's files: evaluation.json, the T and kappa curves as CSV and as figures."""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any

import numpy as np

from bayesdrive.figures import metric_curve
from bayesdrive.metrics.registry import T_CURVE
from bayesdrive.records import atomic_write_json

T_CURVE_METRICS = T_CURVE


def write_outputs(record: dict[str, Any], out: Path) -> None:
    """evaluation.json, t_curve.csv, kappa_curve.csv and the T and kappa figures in `out`."""
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_json(out / "evaluation.json", record)
    rows = record["checkpoints"]
    t_rows = [
        [r["checkpoint"], r["dropout"], r["run_seed"], t, *(r["t"]["metrics"][m][i] for m in T_CURVE_METRICS)]
        for r in rows
        for i, t in enumerate(r["t"]["grid"])
    ]
    _write_csv(out / "t_curve.csv", ["checkpoint", "dropout", "run_seed", "T", *T_CURVE_METRICS], t_rows)
    k_rows = [
        [r["checkpoint"], r["dropout"], r["run_seed"], k, r["kappa"]["rmse"][i], r["kappa"]["human_share"][i]]
        for r in rows
        for i, k in enumerate(r["kappa"]["kappa"])
    ]
    _write_csv(
        out / "kappa_curve.csv", ["checkpoint", "dropout", "run_seed", "kappa", "rmse", "human_share"], k_rows
    )
    by_kind: dict[str, list[dict[str, Any]]] = {}
    for r in rows:
        by_kind.setdefault(str(r["dropout"]), []).append(r)
    for metric in ("rmse", "nll", "calibration_error"):
        groups = _common_grid(by_kind, lambda r, m=metric: (r["t"]["grid"], r["t"]["metrics"][m]))
        if groups:
            grid = next(iter(groups.values()))[0]
            metric_curve(
                grid,
                {k: v for k, (_, v) in groups.items()},
                "T (MC samples)",
                f"{record['split']} {metric}",
                log_x=True,
            ).savefig(out / f"t_curve_{metric}.png", dpi=120)
    for key, label in (("rmse", "blended-command RMSE (1/m)"), ("human_share", "mean human share s")):
        groups = _common_grid(by_kind, lambda r, key=key: (r["kappa"]["kappa"], r["kappa"][key]))
        if groups:
            grid = np.asarray(next(iter(groups.values()))[0])
            x = np.where(grid > 0, grid, np.nan)  # kappa = 0 (network only) has no place on a log axis
            metric_curve(
                x,
                {k: v for k, (_, v) in groups.items()},
                "kappa (Var in units of label_scale$^2$)",
                label,
                log_x=True,
            ).savefig(out / f"kappa_curve_{key}.png", dpi=120)


def _common_grid(by_kind: dict[str, list[dict[str, Any]]], get: Any) -> dict[str, tuple[list, np.ndarray]]:
    """Per dropout kind: the shared x grid and the (runs, len(x)) values (NaN where undefined)."""
    out = {}
    for kind, rows in by_kind.items():
        pairs = [get(r) for r in rows]
        grid = pairs[0][0]
        if all(p[0] == grid for p in pairs):  # None (undefined at T = 1) becomes a gap in the curve
            out[kind] = (grid, np.asarray([[np.nan if v is None else v for v in p[1]] for p in pairs]))
    return out


def _write_csv(path: Path, header: list[str], rows: list[list[Any]]) -> None:
    with open(path, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(header)
        writer.writerows(rows)

"""evaluate.py's files: evaluation.json, the T and kappa curves (CSV and figures), per-frame predictions."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from bayesdrive.figures import KAPPA_CURVES, conformal_figure, evaluation_curves
from bayesdrive.metrics.registry import T_CURVE
from bayesdrive.records import atomic_write, atomic_write_json, write_csv

GROUP_KEYS = ("method", "dropout")  # a curve per uncertainty method and dropout kind
ID_COLUMNS = ("checkpoint", *GROUP_KEYS, "run_seed")


def group_label(entry: dict[str, Any]) -> str:
    """The curve a checkpoint entry belongs to, e.g. "mc_dropout, spatial"."""
    return ", ".join(str(entry.get(k)) for k in GROUP_KEYS)


def curve_groups(entries: list[dict[str, Any]]) -> dict[str, list[dict[str, Any]]]:
    """Checkpoint entries by `group_label`, groups in first-seen order: seeds of one setting pool, methods
    and dropout kinds do not."""
    out: dict[str, list[dict[str, Any]]] = {}
    for entry in entries:
        out.setdefault(group_label(entry), []).append(entry)
    return out


def write_outputs(record: dict[str, Any], out: Path) -> None:
    """evaluation.json, t_curve.csv, kappa_curve.csv and the T and kappa figures in `out`; per checkpoint k
    its frames' predictions in predictions/<k>.npz and, with conformal intervals, conformal_<k>.png."""
    out.mkdir(parents=True, exist_ok=True)
    rows = [{k: v for k, v in r.items() if k != "frames"} for r in record["checkpoints"]]
    for k, entry in enumerate(record["checkpoints"]):
        if entry.get("frames") is None:
            continue
        rows[k]["predictions"] = f"predictions/{k}.npz"
        (out / "predictions").mkdir(exist_ok=True)
        atomic_write(out / rows[k]["predictions"], lambda f, a=entry["frames"]: np.savez(f, **a))
        if entry.get("conformal"):
            levels = record["settings"]["conformal"]["levels"]
            fig = conformal_figure(entry["frames"], entry["frames"], entry["conformal"], levels)
            fig.savefig(out / f"conformal_{k}.png", dpi=120)
    atomic_write_json(out / "evaluation.json", record | {"checkpoints": rows})
    write_csv(
        out / "t_curve.csv",
        [*ID_COLUMNS, "T", *T_CURVE],
        (
            [*(r[c] for c in ID_COLUMNS), t, *(r["t"]["metrics"][m][i] for m in T_CURVE)]
            for r in rows
            for i, t in enumerate(r["t"]["grid"])
        ),
    )
    write_csv(
        out / "kappa_curve.csv",
        [*ID_COLUMNS, "kappa", *KAPPA_CURVES],
        (
            [*(r[c] for c in ID_COLUMNS), k, *(r["kappa"][key][i] for key in KAPPA_CURVES)]
            for r in rows
            for i, k in enumerate(r["kappa"]["kappa"])
        ),
    )
    for (curve, name), fig in evaluation_curves(curve_groups(rows), split=str(record["split"])).items():
        fig.savefig(out / f"{curve}_curve_{name}.png", dpi=120)

"""Metrics over T (prefixes of one draw) and kappa (the blend of control/recorded.py) of a draw."""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from typing import Any

import numpy as np

from bayesdrive.apps.evaluate.draws import Draw
from bayesdrive.control.humans import SimulatedHuman
from bayesdrive.control.recorded import kappa_rows, track_drives
from bayesdrive.metrics import split_metrics
from bayesdrive.metrics.conditions import ood_summary
from bayesdrive.metrics.uncertainty import rmse
from bayesdrive.models.predictor import Predictor
from bayesdrive.seeding import derived_seed


def t_grid(grid: Iterable[int], samples: int) -> list[int]:
    """The T values evaluated: grid entries up to `samples`, and `samples` itself."""
    return sorted({int(t) for t in grid if int(t) <= samples} | {samples})


def prefix_metrics(draw: Draw, grid: Sequence[int], predictor: Predictor) -> dict[str, list[float | None]]:
    """Metric name -> values over `grid`, from the first t passes (the method's predictive, recalibrated)."""
    columns: dict[str, list[float | None]] = {}
    for t in grid:
        mean, var = draw.predictive(predictor, t)
        metrics = split_metrics(draw.target, mean, predictor.recalibration.variance(var))
        for key, value in metrics.items():
            columns.setdefault(key, []).append(value)
    return columns


def human_commands(draw: Draw, human: SimulatedHuman, seed: int) -> np.ndarray:
    """The human's command per frame, drive by drive in time order (each drive its own seed)."""
    order = np.lexsort((draw.time_s, draw.drive))
    drives = [order[draw.drive[order] == d] for d in np.unique(draw.drive)]
    return track_drives(
        human,
        draw.target,
        drives,
        draw.time_s,
        lambda _, rows: derived_seed(seed, "human", str(draw.drive[rows[0]])),
    )


def kappa_curve(
    draw: Draw, kappas: Sequence[float], u_human: np.ndarray, predictor: Predictor
) -> dict[str, Any]:
    """Blended-command RMSE and mean human share per (unitless) kappa, with the network-only and
    human-only RMSE; `var_unit` is the checkpoint's label_scale^2 (control/recorded.py)."""
    mean, raw = draw.predictive(predictor)
    var_unit = float(predictor.label_scale) ** 2
    var = predictor.recalibration.variance(raw)
    rows = kappa_rows(draw.target, mean, var, u_human, kappas, var_unit=var_unit)
    return {
        "kappa": [float(k) for k in kappas],
        "var_unit": var_unit,
        "rmse": [r["rmse"] for r in rows],
        "human_share": [r["mean_share"] for r in rows],
        "rmse_network": rmse(draw.target, mean),
        "rmse_human": rmse(draw.target, u_human),
    }


def other_logs_ood(
    other: Draw,
    own_test: Draw,
    predictor: Predictor,
    other_columns: dict[str, np.ndarray],
    own_columns: Callable[[Draw], dict[str, np.ndarray]],
) -> dict[str, Any]:
    """Does the network know it is somewhere new? The AUROC of the variance and of each novelty score
    (`novelty_*` columns of these frames; `own_columns` gives the own test frames') against its own test."""
    parts = [own_test, other]
    moments = [d.predictive(predictor) for d in parts]
    own = own_columns(own_test)
    scores = {k: np.concatenate([own[k], other_columns[k]]) for k in own if k.startswith("novelty_")}
    arrays = scores | {
        "index": np.arange(sum(len(d.target) for d in parts)),
        "target": np.concatenate([d.target for d in parts]),
        "mean": np.concatenate([m for m, _ in moments]),
        "var": np.concatenate([predictor.recalibration.variance(v) for _, v in moments]),
    }
    return ood_summary(arrays, np.repeat([False, True], [len(own_test.target), len(other.target)]))

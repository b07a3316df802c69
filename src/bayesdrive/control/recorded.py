"""Shared control on recorded frames, built once for `drive.py task=replay` and `evaluate.py`.

On a recorded drive the car's path is the logged one: a simulated human tracks the logged command drive
by drive (`track_drives`), and the blend is scored against the logged command for every kappa
(`kappa_rows`), or every tolerance of the conformal rule (`tolerance_rows`). kappa is unitless
everywhere: the share is computed from Var / `var_unit`, where `var_unit` is the square of the network's
label scale (the RMS curvature it was trained on), so kappa = 1 hands over fully once the network is as
unsure as the signal is large. A kappa in m^2 against the raw variance (1/m^2), as older evaluations
used, is kappa_unitless / label_scale^2.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from bayesdrive.control.blend import ConformalShare, ShareRule
from bayesdrive.control.humans import SimulatedHuman
from bayesdrive.control.metrics import count_runs
from bayesdrive.data.frames import FrameSet
from bayesdrive.errors import ConfigError
from bayesdrive.metrics.uncertainty import rmse

FALLBACK_DT = 0.05  # s, for a drive whose time stamps say nothing (one frame, or all equal)


def frame_dt(times: np.ndarray, hz: float | None = None) -> float:
    """The step of one drive: 1 / `hz` where given, else the median time-stamp step."""
    if hz:
        return 1.0 / float(hz)
    steps = np.diff(times)
    return float(np.median(steps)) if len(steps) and np.median(steps) > 0 else FALLBACK_DT


def track_drives(
    human: SimulatedHuman,
    target: np.ndarray,
    drives: Sequence[np.ndarray],
    times: np.ndarray,
    seed_of: Callable[[int, np.ndarray], int],
    hz: float | None = None,
) -> np.ndarray:
    """The human's command per frame: `drives` are rows of `target` in time order, one array per drive."""
    u_human = np.empty(len(target))
    for n, rows in enumerate(drives):
        u_human[rows], _ = human.track(target[rows], frame_dt(times[rows], hz), seed_of(n, rows))
    return u_human


def kappa_rows(
    target: np.ndarray,
    mean: np.ndarray,
    var: np.ndarray,
    human: np.ndarray,
    kappas: Sequence[float],
    *,
    var_unit: float,
    mode: str = "variance",
    intervention: tuple[float, int] | None = None,
) -> list[dict[str, Any]]:
    """Per kappa: RMSE/MAE of the blended command against the recorded one, mean share, interventions.

    `var_unit` (1/m)^2 is required, as in `ShareRule`: kappa is unitless only against the label scale^2.

    `rmse_same_effort` blends with the constant share mean(s) instead: where the variance tells which frames
    to hand over, `rmse` is below it; where it does not, the uncertainty bought nothing over a fixed split.
    `intervention` (threshold, steps) counts runs of s > threshold longer than `steps`.
    """
    rows = []
    for kappa in kappas:
        rule = ShareRule(kappa=float(kappa), mode=mode, var_unit=var_unit)
        u, s = rule.blend(mean, human, var)
        rows.append(
            {"kappa": rule.kappa, "policy": rule.policy} | _scores(target, mean, human, u, s, intervention)
        )
    return rows


def tolerance_rows(
    target: np.ndarray,
    mean: np.ndarray,
    half_width: np.ndarray,
    human: np.ndarray,
    tolerances: Sequence[float],
    *,
    level: float,
    intervention: tuple[float, int] | None = None,
) -> list[dict[str, Any]]:
    """`kappa_rows` of the conformal rule: per tolerance (1/m), s = 1 where `half_width` exceeds it.

    The columns are the kappa rows' (kappa null), so both rules read side by side at equal mean share.
    """
    rows = []
    for tolerance in tolerances:
        rule = ConformalShare(tolerance=float(tolerance), level=level)
        u, s = rule.blend(mean, human, half_width)
        row = {"share": rule.mode, "tolerance": rule.tolerance, "level": level, "kappa": None}
        rows.append(row | {"policy": rule.policy} | _scores(target, mean, human, u, s, intervention))
    return rows


def _scores(
    target: np.ndarray,
    mean: np.ndarray,
    human: np.ndarray,
    u: np.ndarray,
    s: np.ndarray,
    intervention: tuple[float, int] | None,
) -> dict[str, Any]:
    fixed = (1.0 - s.mean()) * mean + s.mean() * human
    row = {
        "rmse": rmse(target, u),
        "mae": float(np.mean(np.abs(u - target))),
        "mean_share": float(np.mean(s)),
        "rmse_same_effort": rmse(target, fixed),
    }
    if intervention is not None:
        row["interventions"] = count_runs(s > intervention[0], intervention[1])[0]
    return row


def drive_order(frames: FrameSet, split: str) -> list[np.ndarray]:
    """Frame indices of each drive of `split`, in time order."""
    idx = frames.indices(split)
    if not len(idx):
        raise ConfigError(f"replay.split {split!r} has no frames in this data source")
    return [
        d[np.argsort(frames.time_s[d], kind="stable")]
        for d in (idx[frames.drive[idx] == k] for k in np.unique(frames.drive[idx]))
    ]

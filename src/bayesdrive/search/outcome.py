"""A finished job -> the Optuna state and values of its trial.

The job's return value carries the objective(s); its `metrics.json` status, when the task writes one, says
whether it was pruned, failed or diverged (a job that swallowed its exception returns NaN).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import optuna
from hydra.core.utils import JobReturn, JobStatus
from optuna.trial import TrialState

from bayesdrive.records import read_record


@dataclass
class Outcome:
    state: TrialState
    values: list[float] | None = None
    error: str | None = None


def job_dir(ret: JobReturn) -> Path | None:
    try:
        return Path(ret.hydra_cfg.hydra.runtime.output_dir)
    except (AttributeError, TypeError):
        return None


def _status(ret: JobReturn) -> tuple[str | None, str | None]:
    folder = job_dir(ret)
    path = folder / "metrics.json" if folder else None
    if path is None or not path.is_file():
        return None, None
    record = read_record(path)
    return record.get("status"), record.get("error")


def outcome(ret: JobReturn, n_objectives: int) -> Outcome:
    if ret.status == JobStatus.FAILED:
        try:
            ret.return_value  # noqa: B018  (re-raises the job's exception)
        except optuna.TrialPruned:
            return Outcome(TrialState.PRUNED)
        except Exception as err:
            return Outcome(TrialState.FAIL, error=f"{type(err).__name__}: {err}")
    status, error = _status(ret)
    if status == "pruned":
        return Outcome(TrialState.PRUNED)
    if status in ("failed", "diverged"):
        return Outcome(TrialState.FAIL, error=error or status)
    return _values(ret.return_value, n_objectives)


def _values(value: object, n_objectives: int) -> Outcome:
    values = list(value) if isinstance(value, Sequence) and not isinstance(value, str) else [value]
    if len(values) != n_objectives:
        return Outcome(
            TrialState.FAIL, error=f"returned {value!r}, expected {n_objectives} objective value(s)"
        )
    try:
        floats = [float(v) for v in values]  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return Outcome(TrialState.FAIL, error=f"returned {value!r}, not a number")
    if not all(math.isfinite(v) for v in floats):
        return Outcome(TrialState.FAIL, error=f"objective is not finite: {floats}")
    return Outcome(TrialState.COMPLETE, values=floats)

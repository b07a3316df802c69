"""A finished job -> its trial's state: from the return value and the job's metrics.json status."""

from __future__ import annotations

import json
import math
from pathlib import Path

import optuna
import pytest
from hydra.core.utils import JobReturn, JobStatus
from omegaconf import OmegaConf
from optuna.trial import TrialState

from bayesdrive.search.outcome import outcome


def _job(tmp_path: Path, value: object, record: dict | None = None, failed: bool = False) -> JobReturn:
    if record is not None:
        (tmp_path / "metrics.json").write_text(json.dumps(record))
    ret = JobReturn(hydra_cfg=OmegaConf.create({"hydra": {"runtime": {"output_dir": str(tmp_path)}}}))
    ret.status = JobStatus.FAILED if failed else JobStatus.COMPLETED
    ret.return_value = value
    return ret


@pytest.mark.parametrize(
    ("value", "record", "failed", "state", "error"),
    [
        (0.25, {"status": "completed"}, False, TrialState.COMPLETE, None),
        (0.25, None, False, TrialState.COMPLETE, None),  # a task without metrics.json
        (math.nan, {"status": "pruned"}, False, TrialState.PRUNED, None),
        (optuna.TrialPruned("epoch 1"), None, True, TrialState.PRUNED, None),
        (
            math.nan,
            {"status": "failed", "error": "ConfigError: seed must be >= 0"},
            False,
            TrialState.FAIL,
            "ConfigError: seed must be >= 0",
        ),
        (
            math.nan,
            {"status": "diverged", "error": "non-finite training loss"},
            False,
            TrialState.FAIL,
            "non-finite training loss",
        ),
        (RuntimeError("boom"), None, True, TrialState.FAIL, "RuntimeError: boom"),
        (math.nan, {"status": "completed"}, False, TrialState.FAIL, "objective is not finite: [nan]"),
        (None, {"status": "completed"}, False, TrialState.FAIL, "returned None, not a number"),
    ],
)
def test_single_objective(tmp_path: Path, value, record, failed, state, error) -> None:
    result = outcome(_job(tmp_path, value, record, failed), n_objectives=1)
    assert (result.state, result.error) == (state, error)
    assert result.values == ([0.25] if state == TrialState.COMPLETE else None)


def test_multi_objective_needs_one_value_per_direction(tmp_path: Path) -> None:
    assert outcome(_job(tmp_path, [0.1, 0.4]), n_objectives=2).values == [0.1, 0.4]
    short = outcome(_job(tmp_path, 0.1), n_objectives=2)
    assert short.state == TrialState.FAIL and "expected 2 objective value(s)" in short.error

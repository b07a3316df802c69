"""Write the study's outcome to the sweep dir: best trial, or the Pareto front of a multi-objective study."""

from __future__ import annotations

from collections import Counter
from pathlib import Path
from typing import Any

import optuna
from omegaconf import OmegaConf
from optuna.trial import FrozenTrial, TrialState

from bayesdrive.search.budget import counted

RESULTS_FILE = "optimization_results.yaml"


def _entry(trial: FrozenTrial) -> dict[str, Any]:
    return {"number": trial.number, "params": trial.params, "values": trial.values}


def summary(study: optuna.Study, n_trials: int, storage: str) -> dict[str, Any]:
    trials = counted(study.get_trials(deepcopy=False))
    result: dict[str, Any] = {
        "study_name": study.study_name,
        "storage": storage,
        "directions": [d.name.lower() for d in study.directions],
        "n_trials": n_trials,
        "states": dict(Counter(t.state.name for t in trials)),
    }
    if not any(t.state == TrialState.COMPLETE for t in trials):
        return result | {"best_params": None, "best_value": None}
    if len(study.directions) > 1:
        return result | {"pareto_front": [_entry(t) for t in study.best_trials]}
    best = study.best_trial
    return result | {"best_trial": best.number, "best_params": best.params, "best_value": best.value}


def write_summary(sweep_dir: Path, result: dict[str, Any]) -> Path:
    path = sweep_dir / RESULTS_FILE
    OmegaConf.save(OmegaConf.create(result), path)
    return path

"""`n_trials` is the study's total target, shared by every worker and every resumed run.

A trial counts once it is WAITING, RUNNING or finished, except a trial whose worker died (heartbeat gone
stale) and that was re-queued: its retry counts instead. Trials that lost a race for the last places are
marked `surplus` and do not count either.
"""

from __future__ import annotations

import optuna
from optuna.trial import FrozenTrial, TrialState

SURPLUS = "surplus"


def counted(trials: list[FrozenTrial]) -> list[FrozenTrial]:
    retried = {n for t in trials for n in t.system_attrs.get("retry_history", [])}
    return [t for t in trials if t.number not in retried and not t.user_attrs.get(SURPLUS)]


def available(study: optuna.Study, n_trials: int) -> int:
    """How many trials this worker may still ask for (queued ones are asked first)."""
    trials = counted(study.get_trials(deepcopy=False))
    started = sum(t.state != TrialState.WAITING for t in trials)
    return max(0, n_trials - started)


def running(study: optuna.Study) -> int:
    return sum(t.state == TrialState.RUNNING for t in counted(study.get_trials(deepcopy=False)))


def is_surplus(study: optuna.Study, number: int, n_trials: int) -> bool:
    """True when other workers took the last places between our count and our ask."""
    trials = counted(study.get_trials(deepcopy=False))
    return sum(t.number <= number for t in trials) > n_trials

"""The trial budget on real SQLite and journal storages: counts, surplus, re-queued trials of dead workers."""

from __future__ import annotations

import time
from pathlib import Path

import optuna
import pytest
from optuna.trial import TrialState

from bayesdrive.search import budget
from bayesdrive.search.storage import StorageError, absolute_url, open_storage

pytestmark = pytest.mark.filterwarnings(
    "ignore::optuna.exceptions.ExperimentalWarning", "ignore:Heartbeat of storage:UserWarning"
)


@pytest.fixture(params=["sqlite", "journal"])
def url(request: pytest.FixtureRequest, tmp_path: Path) -> str:
    if request.param == "journal":
        return f"journal://{tmp_path}/search.log"
    return f"sqlite:///{tmp_path}/search.db"


def _study(storage: optuna.storages.BaseStorage) -> optuna.Study:
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    return optuna.create_study(study_name="s", storage=storage, load_if_exists=True)


def test_queued_and_finished_trials_fill_the_budget(url: str) -> None:
    study = _study(open_storage(url))
    study.enqueue_trial({"x": 0.5})
    assert budget.available(study, 3) == 3  # a queued trial is asked first, not on top of the target
    for value in (1.0, 2.0):
        trial = study.ask({"x": optuna.distributions.FloatDistribution(0, 1)})
        study.tell(trial, value)
    assert trial.number == 1 and budget.available(study, 3) == 1
    running = study.ask()
    assert budget.available(study, 3) == 0 and budget.running(study) == 1
    study.tell(running, state=TrialState.FAIL)
    assert budget.available(study, 3) == 0 and budget.running(study) == 0


def test_trial_past_the_target_is_surplus(url: str) -> None:
    study = _study(open_storage(url))
    first, second, third = (study.ask() for _ in range(3))  # three workers raced for two places
    assert [budget.is_surplus(study, t.number, 2) for t in (first, second, third)] == [False, False, True]
    third.set_user_attr(budget.SURPLUS, True)
    study.tell(third, state=TrialState.FAIL)
    assert len(budget.counted(study.get_trials())) == 2 and budget.available(study, 2) == 0


def test_stale_trial_is_failed_and_requeued_once(url: str) -> None:
    storage = open_storage(url, heartbeat_interval=1, grace_period=1, max_retry=1)
    study = _study(storage)
    dead = study.ask({"x": optuna.distributions.FloatDistribution(0, 1)})
    storage.record_heartbeat(dead._trial_id)
    time.sleep(2.5)  # its worker is gone: no heartbeat for longer than the grace period
    optuna.storages.fail_stale_trials(study)
    trials = study.get_trials()
    assert [t.state for t in trials] == [TrialState.FAIL, TrialState.WAITING]
    assert trials[1].params == dead.params and trials[1].system_attrs["failed_trial"] == dead.number
    assert [t.number for t in budget.counted(trials)] == [1] and budget.available(study, 1) == 1
    retry = study.ask()
    assert retry.number == 1 and retry.params == dead.params


def test_relative_sqlite_path_is_made_absolute(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    assert absolute_url("sqlite:///outputs/a.db") == f"sqlite:///{tmp_path}/outputs/a.db"
    assert (
        absolute_url("postgresql+psycopg://u:p@db:5432/x?sslmode=require")
        == "postgresql+psycopg://u:p@db:5432/x?sslmode=require"
    )


def test_relative_journal_path_is_made_absolute(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    assert absolute_url("journal://outputs/a.log") == f"journal://{tmp_path}/outputs/a.log"


@pytest.mark.parametrize(
    ("url", "reason"),
    [
        ("nosuchdb://me:s3cret@127.0.0.1/x", "unknown database driver 'nosuchdb'"),
        ("postgresql://me:s3cret@127.0.0.1:1/x", "cannot connect"),  # nothing listens on port 1
        ("mysql+nosuchdriver://me:s3cret@127.0.0.1/x", "unknown database driver"),
    ],
)
def test_storage_that_cannot_open_names_the_masked_url(url: str, reason: str) -> None:
    with pytest.raises(StorageError) as err:
        open_storage(url)
    message = str(err.value)
    assert "me:***@127.0.0.1" in message and reason in message and "s3cret" not in message
    assert "\n" not in message

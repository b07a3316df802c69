"""Open the Optuna storage that several processes share: any SQLAlchemy URL (SQLite, PostgreSQL, MySQL) or an
append-only journal file (`journal:///shared/fs/study.log`) for clusters with a shared file system and no
database server. Either way running trials send heartbeats, so trials of killed workers turn FAIL and are
re-queued once."""

from __future__ import annotations

import fcntl
import importlib.util
import re
import time
import warnings
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import optuna
import sqlalchemy.exc
from optuna.storages import BaseStorage
from optuna.storages._heartbeat import BaseHeartbeat
from optuna.storages.journal import JournalFileBackend, JournalStorage
from optuna.trial import FrozenTrial, TrialState
from sqlalchemy.engine import make_url

SQLITE_TIMEOUT_S = 60  # writers wait for each other instead of failing with "database is locked"
JOURNAL = "journal://"
HEARTBEAT_ATTR = "heartbeat"  # journal storage: a running trial's last heartbeat (Unix time)


class StorageError(Exception):
    """A storage that cannot be opened: an unknown driver, a missing driver, a server that refuses."""


def masked(url: str) -> str:
    """`url` without its password, for messages, logs and results files."""
    if url.startswith(JOURNAL):
        return url
    try:
        return make_url(url).render_as_string(hide_password=True)
    except sqlalchemy.exc.ArgumentError:
        return re.sub(r"(://[^:/@]*:)[^@]*@", r"\1***@", url)


def absolute_url(url: str) -> str:
    """A SQLite or journal URL with a relative path becomes absolute: every job and worker opens one file."""
    if url.startswith(JOURNAL):
        return JOURNAL + str(Path(url[len(JOURNAL) :]).resolve())
    try:
        parsed = make_url(url)
    except sqlalchemy.exc.ArgumentError as err:
        raise StorageError(f"storage {masked(url)}: not a storage URL ({err})") from None
    if parsed.drivername == "postgresql" and importlib.util.find_spec("psycopg2") is None:
        parsed = parsed.set(drivername="postgresql+psycopg")  # the `postgres` extra's driver (psycopg 3)
    elif parsed.get_backend_name() != "sqlite" or not parsed.database or parsed.database == ":memory:":
        return url
    else:
        parsed = parsed.set(database=str(Path(parsed.database).resolve()))
    return parsed.render_as_string(hide_password=False)


@contextmanager
def _creation_lock(url: str) -> Iterator[None]:
    """Serialise table creation of a new SQLite file across processes (the check-then-create races)."""
    parsed = make_url(url)
    if parsed.get_backend_name() != "sqlite" or not parsed.database or parsed.database == ":memory:":
        yield
        return
    path = Path(parsed.database)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path.with_name(f".{path.name}.lock"), "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        yield


CREATE_ATTEMPTS = 5


def _rdb_storage(url: str, **kwargs: Any) -> optuna.storages.RDBStorage:
    """RDBStorage, retried when another worker is creating a new server database's schema at this moment.

    Optuna checks for its tables, then creates them: two workers starting on an empty PostgreSQL database
    both create, and the second fails on a type or table that "already exists"; a retry finds them.
    """
    for attempt in range(CREATE_ATTEMPTS - 1):
        try:
            return optuna.storages.RDBStorage(url, **kwargs)
        except (sqlalchemy.exc.IntegrityError, sqlalchemy.exc.ProgrammingError) as err:
            if "already exists" not in str(err):
                raise
            time.sleep(0.2 * (attempt + 1))
    return optuna.storages.RDBStorage(url, **kwargs)


class HeartbeatJournalStorage(JournalStorage, BaseHeartbeat):
    """Optuna's journal storage with the heartbeat RDBStorage has: a beat is a trial system attr, a trial
    whose last beat (or start) is older than `grace_period` is stale."""

    def __init__(
        self,
        path: Path,
        heartbeat_interval: int | None = None,
        grace_period: int | None = None,
        stale_callback: Callable[[optuna.Study, FrozenTrial], None] | None = None,
    ) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        super().__init__(JournalFileBackend(str(path)))
        self.heartbeat_interval = heartbeat_interval
        self.grace_period = grace_period or (2 * heartbeat_interval if heartbeat_interval else None)
        self.stale_callback = stale_callback

    def record_heartbeat(self, trial_id: int) -> None:
        self.set_trial_system_attr(trial_id, HEARTBEAT_ATTR, time.time())

    def _get_stale_trial_ids(self, study_id: int) -> list[int]:
        assert self.grace_period is not None
        now = time.time()
        stale = []
        for trial in self.get_all_trials(study_id, deepcopy=False, states=(TrialState.RUNNING,)):
            start = trial.datetime_start.timestamp() if trial.datetime_start else now
            if now - float(trial.system_attrs.get(HEARTBEAT_ATTR, start)) > self.grace_period:
                stale.append(trial._trial_id)
        return stale

    def get_heartbeat_interval(self) -> int | None:
        return self.heartbeat_interval

    def get_heartbeat_stale_trial_callback(self) -> Callable[[optuna.Study, FrozenTrial], None] | None:
        return self.stale_callback


def open_storage(
    url: str,
    heartbeat_interval: int | None = None,
    grace_period: int | None = None,
    max_retry: int | None = None,
) -> BaseStorage:
    """The storage behind `url`; raises StorageError naming the URL (password masked) if it cannot open."""
    url = absolute_url(url)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        retry = (
            optuna.storages.RetryHeartbeatStaleTrialCallback(max_retry=max_retry)
            if heartbeat_interval
            else None
        )
        if url.startswith(JOURNAL):
            return HeartbeatJournalStorage(Path(url[len(JOURNAL) :]), heartbeat_interval, grace_period, retry)
        return _open_rdb(url, heartbeat_interval, grace_period, retry)


def _open_rdb(
    url: str,
    heartbeat_interval: int | None,
    grace_period: int | None,
    retry: Callable[[optuna.Study, FrozenTrial], None] | None,
) -> optuna.storages.RDBStorage:
    engine_kwargs = {"connect_args": {"timeout": SQLITE_TIMEOUT_S}} if url.startswith("sqlite") else {}
    try:
        with _creation_lock(url):
            return _rdb_storage(
                url,
                engine_kwargs=engine_kwargs,
                heartbeat_interval=heartbeat_interval,
                grace_period=grace_period,
                heartbeat_stale_trial_callback=retry,
            )
    except sqlalchemy.exc.NoSuchModuleError:
        raise StorageError(
            f"storage {masked(url)}: unknown database driver {make_url(url).drivername!r}"
        ) from None
    except ImportError as err:
        raise StorageError(f"storage {masked(url)}: driver not installed ({err})") from None
    except sqlalchemy.exc.OperationalError as err:
        reason = " ".join(str(err.orig or err).split())[:300]
        raise StorageError(f"storage {masked(url)}: cannot connect: {reason}") from None

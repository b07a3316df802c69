"""The `optuna` sweeper on the storages a cluster shares: a real PostgreSQL server (scripts/postgres-local.sh)
and Optuna's journal file. Workers are separate `train.py -m` processes on the tiny world."""

from __future__ import annotations

import json
import signal
import socket
import subprocess
import sys
import time
import urllib.request
import uuid
from pathlib import Path

import optuna
import pytest
from optuna.trial import TrialState
from test_search_sweeper import (
    ROOT,
    assert_results_match_study,
    command,
    env,
    pruning_scenario,
    states,
    trials,
    two_workers_scenario,
)

from bayesdrive.search.budget import SURPLUS, counted
from bayesdrive.search.storage import open_storage

pytestmark = pytest.mark.slow


@pytest.fixture(params=[pytest.param("postgres", marks=pytest.mark.postgres), "journal"])
def shared_storage(request: pytest.FixtureRequest, tmp_path: Path) -> str:
    if request.param == "postgres":
        return request.getfixturevalue("postgres_url")
    return f"journal://{tmp_path}/study.log"


def fresh_name(prefix: str) -> str:
    """A study name no earlier run left in the (persistent) database."""
    return f"{prefix}-{uuid.uuid4().hex[:8]}"


@pytest.mark.postgres
def test_two_postgres_workers_run_disjoint_trials_to_n_trials(tmp_path: Path, postgres_url: str) -> None:
    two_workers_scenario(tmp_path, postgres_url, fresh_name("pair"), 4)


def test_killed_worker_trial_is_failed_by_heartbeat_and_requeued(tmp_path: Path, shared_storage: str) -> None:
    name, n_trials = fresh_name("kill"), 3
    overrides = (f"hydra.sweeper.study_name={name}", f"hydra.sweeper.n_trials={n_trials}")
    marker = tmp_path / "a-is-training"
    hold = (  # worker a's first trial waits inside its first epoch until the test kills a
        "+callbacks.wait._target_=crash_callback.WaitForSignalAtEpoch",
        "+callbacks.wait.epoch=0",
        f"+callbacks.wait.marker={marker}",
    )
    worker_env = env() | {"PYTHONPATH": str(ROOT / "tests")}
    a = subprocess.Popen(
        command(tmp_path, "a", *overrides, *hold, storage=shared_storage),
        cwd=tmp_path,
        env=worker_env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    deadline = time.monotonic() + 600
    while not marker.exists():
        assert a.poll() is None and time.monotonic() < deadline, "worker a never started its trial"
        time.sleep(0.5)
    a.send_signal(signal.SIGKILL)  # mid-trial: no tell, no more heartbeats
    a.wait()
    (held,) = [t for t in trials(tmp_path, name, shared_storage) if t.state == TrialState.RUNNING]

    b = subprocess.run(
        command(tmp_path, "b", *overrides, storage=shared_storage),
        cwd=tmp_path,
        env=worker_env,
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert b.returncode == 0, b.stderr[-3000:]
    after = trials(tmp_path, name, shared_storage)
    live = counted(after)
    assert len(live) == n_trials and states(live) == ["COMPLETE"] * n_trials
    dead = after[held.number]
    assert dead.state == TrialState.FAIL and dead.user_attrs.get(SURPLUS) is None  # failed by heartbeat
    assert [t.params for t in live if t.system_attrs.get("failed_trial") == held.number] == [held.params]
    assert {Path(t.user_attrs["job_dir"]).parent.name for t in live} == {"b"}
    assert_results_match_study(tmp_path / "b" / "optimization_results.yaml", name, shared_storage)


@pytest.mark.postgres
def test_pruning_through_postgres(tmp_path: Path, postgres_url: str) -> None:
    pruning_scenario(tmp_path, postgres_url, fresh_name("prune"))


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _get(url: str) -> dict:
    with urllib.request.urlopen(url, timeout=10) as response:
        return json.load(response)


@pytest.mark.postgres
def test_dashboard_serves_the_postgres_study(tmp_path: Path, postgres_url: str) -> None:
    name = fresh_name("dash")
    study = optuna.create_study(study_name=name, storage=open_storage(postgres_url))
    study.optimize(lambda t: (t.suggest_float("lr", 1e-4, 1e-1, log=True) - 0.01) ** 2, n_trials=3)
    port = _free_port()
    dashboard = subprocess.Popen(
        [str(Path(sys.executable).with_name("optuna-dashboard")), postgres_url, "--host", "127.0.0.1"]
        + ["--port", str(port), "--quiet"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        studies = _wait_for_dashboard(f"http://127.0.0.1:{port}", dashboard)
        (served,) = [s for s in studies if s["study_name"] == name]
        detail = _get(f"http://127.0.0.1:{port}/api/studies/{served['study_id']}")
    finally:
        dashboard.terminate()
        dashboard.wait(timeout=30)
    assert [t["number"] for t in detail["trials"]] == [0, 1, 2]
    assert [t["values"][0] for t in detail["trials"]] == pytest.approx([t.value for t in study.trials])
    assert [float(t["params"][0]["param_external_value"]) for t in detail["trials"]] == pytest.approx(
        [t.params["lr"] for t in study.trials]
    )


def _wait_for_dashboard(base: str, proc: subprocess.Popen) -> list[dict]:
    """The study list, once the server answers (it needs a few seconds to start)."""
    for _ in range(120):
        assert proc.poll() is None, proc.communicate()[1][-2000:]
        try:
            return _get(f"{base}/api/studies")["study_summaries"]
        except OSError:
            time.sleep(0.5)
    raise AssertionError("optuna-dashboard did not answer within 60 s")


def _search(tmp_path: Path, storage: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        command(tmp_path, "run", "hydra.sweeper.n_trials=1", storage=storage),
        cwd=tmp_path,
        env=env(),
        capture_output=True,
        text=True,
        timeout=600,
    )


@pytest.mark.parametrize(
    ("storage", "reason"),
    [
        ("nosuchdb://user:s3cret@127.0.0.1/x", "unknown database driver 'nosuchdb'"),
        ("postgresql://user:s3cret@127.0.0.1:1/x", "cannot connect"),  # a postgres port nothing listens on
    ],
    ids=["unknown-driver", "postgres-refuses"],
)
def test_bad_storage_is_one_line_naming_the_url(tmp_path: Path, storage: str, reason: str) -> None:
    done = _search(tmp_path, storage)
    assert done.returncode != 0
    lines = [ln for ln in done.stderr.splitlines() if "127.0.0.1" in ln]
    assert len(lines) == 1 and reason in lines[0], done.stderr[-3000:]
    assert "user:***@127.0.0.1" in lines[0] and "s3cret" not in done.stderr + done.stdout
    assert "Traceback" not in done.stderr
    assert not list(tmp_path.rglob("metrics.json")) and not list(tmp_path.rglob("optimization_results.yaml"))


@pytest.mark.postgres
def test_workers_starting_together_on_an_empty_postgres_database_all_open_it(postgres_url: str) -> None:
    """Optuna checks for its schema, then creates it: workers that start together race on the creation."""
    import threading

    import sqlalchemy

    schema = (
        f"empty_{uuid.uuid4().hex[:8]}"  # an empty namespace: Optuna's types and tables are not there yet
    )
    engine = sqlalchemy.create_engine(postgres_url)
    with engine.begin() as connection:
        connection.execute(sqlalchemy.text(f"CREATE SCHEMA {schema}"))
    url = f"{postgres_url}?options=-csearch_path%3D{schema}"
    errors: list[BaseException] = []
    start = threading.Barrier(4)

    def worker() -> None:
        start.wait()
        try:
            optuna.create_study(storage=open_storage(url), study_name=fresh_name("race"))
        except BaseException as err:  # noqa: BLE001 - the test reports every worker's failure
            errors.append(err)

    threads = [threading.Thread(target=worker) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert errors == []
    assert len(optuna.get_all_study_summaries(open_storage(url))) == 4

"""The `optuna` sweeper end to end: real `train.py -m` processes on the tiny world, one SQLite study.

Each test starts the Hydra app in subprocesses (a few seconds per trial) and reads the study back.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections import Counter
from collections.abc import Sequence
from pathlib import Path

import optuna
import pytest
from omegaconf import OmegaConf
from optuna.trial import FrozenTrial, TrialState

from bayesdrive.records import read_record
from bayesdrive.search.budget import SURPLUS, counted
from bayesdrive.search.storage import absolute_url, masked, open_storage

ROOT = Path(__file__).resolve().parents[2]
TINY = ("debug=fast", "mc.precision=fp32", "trainer.max_epochs=1", "hydra.sweeper.heartbeat_interval=1")

pytestmark = pytest.mark.slow


def sqlite_url(tmp_path: Path) -> str:
    return f"sqlite:///{tmp_path}/search.db"


def command(
    tmp_path: Path, run: str, *overrides: str, search: str = "steering", storage: str | None = None
) -> list[str]:
    return [
        sys.executable,
        str(ROOT / "train.py"),
        "-m",
        f"hparams_search={search}",
        *TINY,
        f"hydra.sweeper.storage={storage or sqlite_url(tmp_path)}",
        f"hydra.sweep.dir={tmp_path}/{run}",
        *overrides,
    ]


def env() -> dict[str, str]:
    return {**os.environ, "OMP_NUM_THREADS": "1", "HYDRA_FULL_ERROR": "0"}


def sweep(
    tmp_path: Path, run: str, *overrides: str, search: str = "steering", storage: str | None = None
) -> subprocess.CompletedProcess:
    return subprocess.run(
        command(tmp_path, run, *overrides, search=search, storage=storage),
        cwd=tmp_path,
        env=env(),
        capture_output=True,
        text=True,
        timeout=900,
    )


def trials(tmp_path: Path, study_name: str, storage: str | None = None) -> list[FrozenTrial]:
    backend = open_storage(storage or sqlite_url(tmp_path))
    return optuna.load_study(study_name=study_name, storage=backend).get_trials()


def states(ts: Sequence[FrozenTrial]) -> list[str]:
    return [t.state.name for t in ts]


def test_search_killed_mid_study_resumes_to_its_target(tmp_path: Path) -> None:
    overrides = ("hydra.sweeper.study_name=resume", "hydra.sweeper.n_trials=5", "hydra/sweeper/pruner=none")
    worker = subprocess.Popen(
        command(tmp_path, "first", *overrides),
        cwd=tmp_path,
        env=env(),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    deadline = time.time() + 600
    before: list[FrozenTrial] = []
    while time.time() < deadline and worker.poll() is None:
        time.sleep(0.5)
        if (tmp_path / "search.db").exists():
            before = trials(tmp_path, "resume") if _has_study(tmp_path, "resume") else []
            if states(before).count("COMPLETE") >= 2 and "RUNNING" in states(before):
                break
    worker.send_signal(signal.SIGKILL)
    worker.wait()
    before = trials(tmp_path, "resume")
    done_before = {t.number: t.value for t in before if t.state == TrialState.COMPLETE}
    assert len(done_before) >= 2 and len(before) < 5

    result = sweep(tmp_path, "second", *overrides)
    assert result.returncode == 0, result.stderr[-2000:]
    after = trials(tmp_path, "resume")
    live = counted(after)
    assert len(live) == 5 and states(live) == ["COMPLETE"] * 5
    assert {t.number: t.value for t in after if t.number in done_before} == done_before  # finished ones stay
    killed = [t for t in after if t not in live]
    assert len(killed) == states(before).count("RUNNING")
    for dead in killed:  # the killed worker's running trial: FAIL, its params re-run once as a new trial
        assert dead.state == TrialState.FAIL and dead.user_attrs.get(SURPLUS) is None
        assert [t.params for t in live if t.system_attrs.get("failed_trial") == dead.number] == [dead.params]
    params = [tuple(sorted(t.params.items())) for t in live]
    assert len(set(params)) == 5  # the resumed sampler did not replay the first run's configurations
    summary = OmegaConf.load(tmp_path / "second" / "optimization_results.yaml")
    best = min(live, key=lambda t: t.value)
    assert summary.states.COMPLETE == 5 and summary.best_trial == best.number
    assert summary.best_value == pytest.approx(best.value) and dict(summary.best_params) == best.params


def _has_study(tmp_path: Path, name: str) -> bool:
    try:
        trials(tmp_path, name)
    except KeyError:
        return False
    return True


def test_two_workers_share_one_study(tmp_path: Path) -> None:
    two_workers_scenario(tmp_path, sqlite_url(tmp_path), "pair", 6)


def two_workers_scenario(tmp_path: Path, storage: str, study_name: str, n_trials: int) -> None:
    """Two worker processes on one study: disjoint trials, exactly `n_trials` counted, each run once."""
    overrides = (
        f"hydra.sweeper.study_name={study_name}",
        f"hydra.sweeper.n_trials={n_trials}",
        "hydra/sweeper/pruner=none",
    )
    workers = [
        subprocess.Popen(
            command(tmp_path, run, *overrides, storage=storage),
            cwd=tmp_path,
            env=env(),
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
        )
        for run in ("a", "b")
    ]
    errors = [w.communicate(timeout=900)[1] for w in workers]
    assert [w.returncode for w in workers] == [0, 0], errors[0][-1500:] + errors[1][-1500:]
    all_trials = trials(tmp_path, study_name, storage)
    live = counted(all_trials)
    assert len(live) == n_trials and states(live) == ["COMPLETE"] * n_trials
    assert all(t.user_attrs.get(SURPLUS) for t in all_trials if t not in live)  # lost races, never launched
    worker_of = {t.number: Path(t.user_attrs["job_dir"]).parent.name for t in live}
    assert set(worker_of.values()) == {"a", "b"}  # both workers ran trials
    jobs = sorted(tmp_path.glob("[ab]/*/metrics.json"))
    assert len(jobs) == n_trials  # every trial ran exactly once
    assert len({tuple(sorted(t.params.items())) for t in live}) == n_trials
    for run in ("a", "b"):  # each worker's results file describes the whole shared study
        assert_results_match_study(tmp_path / run / "optimization_results.yaml", study_name, storage)


def assert_results_match_study(path: Path, study_name: str, storage: str) -> None:
    """The sweep's results file says what `optuna.load_study` reads from the storage."""
    study = optuna.load_study(study_name=study_name, storage=open_storage(storage))
    results = OmegaConf.to_container(OmegaConf.load(path))
    assert results["states"] == dict(Counter(t.state.name for t in counted(study.trials)))
    assert results["storage"] == masked(absolute_url(storage))  # never the password
    assert results["best_trial"] == study.best_trial.number and results["best_params"] == study.best_params
    assert results["best_value"] == pytest.approx(study.best_value)


def test_pruning_stops_planted_bad_configuration(tmp_path: Path) -> None:
    pruning_scenario(tmp_path, sqlite_url(tmp_path), "prune")


def pruning_scenario(tmp_path: Path, storage: str, study_name: str) -> None:
    """Planted trials: two good, one pruned after epoch 0, one invalid; the jobs report through `storage`."""
    study = optuna.create_study(study_name=study_name, storage=open_storage(storage))
    good = {"model.optimizer.momentum": 0.9, "dropout.keep_prob.conv": 0.9, "dropout.keep_prob.fc": 0.5}
    planted = [
        good | {"model.optimizer.lr": 1e-3},
        good | {"model.optimizer.lr": 2e-3},
        good | {"model.optimizer.lr": 0.05},  # in this world: val RMSE ~20x the others after one epoch
        good | {"model.optimizer.lr": 1e-3, "dropout.keep_prob.fc": 0.0},  # invalid: the job raises
    ]
    for params in planted:
        study.enqueue_trial(params)
    result = sweep(
        tmp_path,
        "run",
        f"hydra.sweeper.study_name={study_name}",
        "hydra.sweeper.n_trials=4",
        "trainer.max_epochs=3",
        "data.source.seed=2",
        "hydra.sweeper.max_failure_rate=0.0",
        "hydra/sweeper/pruner=median",
        "hydra.sweeper.pruner.n_startup_trials=2",
        "dropout.keep_prob.fc=interval(0.0, 1.0)",  # a sweep argument: replaces the config's range
        storage=storage,
    )
    good_a, good_b, bad, invalid = trials(tmp_path, study_name, storage)
    assert states([good_a, good_b, bad, invalid]) == ["COMPLETE", "COMPLETE", "PRUNED", "FAIL"]
    assert sorted(good_a.intermediate_values) == [0, 1, 2]
    assert sorted(bad.intermediate_values) == [0]  # stopped after its first epoch
    first_epoch = max(good_a.intermediate_values[0], good_b.intermediate_values[0])
    assert bad.value == bad.intermediate_values[0] > 10 * first_epoch
    record = read_record(Path(bad.user_attrs["job_dir"]) / "metrics.json")
    assert record["status"] == "pruned" and "pruned at epoch 0" in record["error"]
    assert "dropout.keep_prob.fc must be in (0, 1]" in invalid.user_attrs["error"]
    # 1 of 4 failed, above max_failure_rate=0: the search stops with a one-line reason and a non-zero exit
    assert result.returncode != 0 and "above hydra.sweeper.max_failure_rate=0.0" in result.stderr


def test_multi_objective_study_writes_pareto_front(tmp_path: Path) -> None:
    result = sweep(
        tmp_path,
        "run",
        "hydra.sweeper.study_name=pareto",
        "hydra.sweeper.n_trials=4",
        "hydra.sweeper.sampler.population_size=2",
        search="steering_pareto",
    )
    assert result.returncode == 0, result.stderr[-2000:]
    study = optuna.load_study(study_name="pareto", storage=open_storage(f"sqlite:///{tmp_path}/search.db"))
    assert states(study.trials) == ["COMPLETE"] * 4 and all(len(t.values) == 2 for t in study.trials)
    assert all(not t.intermediate_values for t in study.trials)  # nothing to prune in a multi-objective study
    summary = OmegaConf.to_container(OmegaConf.load(tmp_path / "run" / "optimization_results.yaml"))
    front = summary["pareto_front"]
    assert sorted(e["number"] for e in front) == sorted(t.number for t in study.best_trials)
    for entry in front:  # no trial dominates a front member
        dominated = [
            t for t in study.trials if t.values != entry["values"] and _dominates(t.values, entry["values"])
        ]
        assert dominated == []


def _dominates(a: list[float], b: list[float]) -> bool:
    return all(x <= y for x, y in zip(a, b, strict=True))

"""Progress of a multirun: jobs done of planned, failures, elapsed time and an estimate of the rest.

`SweepProgress`, a Hydra callback (conf/hydra/default.yaml), keeps `<sweep dir>/progress.json` and prints
one line after every job. Jobs may run in other processes (joblib workers, SLURM tasks), so each job
updates the file itself, read-modify-write under a file lock, and the sweep's own process writes the
first and the last state.
"""

from __future__ import annotations

import fcntl
import json
import time
from collections import Counter
from collections.abc import Iterator
from contextlib import contextmanager
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.errors import HydraException
from hydra.experimental.callback import Callback
from hydra.types import RunMode
from omegaconf import DictConfig, OmegaConf

from bayesdrive.records import atomic_write_json

PROGRESS_FILE = "progress.json"
LOCK_FILE = ".progress.lock"
RUNNING = "running"


def planned_jobs(cfg: DictConfig) -> int | None:
    """How many jobs the sweep launches: the basic sweeper's grid of its params and the command line, an
    Optuna sweep's n_trials (the study's total, so an upper bound when a study is resumed); else None."""
    sweeper = cfg.hydra.sweeper
    if str(sweeper.get("_target_", "")).endswith(".BasicSweeper"):
        from hydra._internal.core_plugins.basic_sweeper import BasicSweeper

        params = [f"{k}={v}" for k, v in (sweeper.get("params") or {}).items()]
        task = OmegaConf.to_container(cfg.hydra.overrides.task, resolve=False)
        try:
            overrides = OverridesParser.create().parse_overrides([*params, *task])  # type: ignore[misc]
            return sum(len(batch) for batch in BasicSweeper.split_arguments(overrides, None))
        except (HydraException, ValueError):  # e.g. a glob() sweep, which needs the config loader
            return None
    trials = sweeper.get("n_trials")
    return int(trials) if isinstance(trials, int) else None


def _duration(seconds: float) -> str:
    seconds = int(round(seconds))
    h, rest = divmod(seconds, 3600)
    return f"{h}h {rest // 60:02d}m" if h else f"{rest // 60}m {rest % 60:02d}s"


def summarise(state: dict[str, Any], now: float | None = None) -> dict[str, Any]:
    """The counts, elapsed time, estimate of the rest and one console line of a progress state."""
    now = time.time() if now is None else now
    statuses = Counter(state.get("jobs", {}).values())
    running = statuses.pop(RUNNING, 0)
    done = sum(statuses.values())
    failures = {s: n for s, n in sorted(statuses.items()) if s != "completed"}
    planned = state.get("planned")
    elapsed = max(0.0, now - state["started"])
    eta = elapsed / done * max(planned - done, 0) if planned is not None and done else None
    outcomes = ", ".join(f"{n} {s}" for s, n in sorted(statuses.items())) or "none yet"
    stopped = state.get("stopped")
    stage = f"stopped by {stopped['signal']}" if stopped else "progress"
    stage = "finished" if state.get("finished") else stage
    line = (
        f"sweep {stage}: {done}/{planned or '?'} jobs done "
        f"({outcomes}), {running} running, elapsed {_duration(elapsed)}"
        + ("" if state.get("finished") or stopped or eta is None else f", ETA {_duration(eta)}")
    )
    return state | {
        "done": done,
        "completed": statuses.get("completed", 0),
        "failed": sum(failures.values()),
        "failures": failures,
        "running": running,
        "elapsed_s": round(elapsed, 1),
        "eta_s": None if eta is None else round(eta, 1),
        "updated_utc": datetime.fromtimestamp(now, timezone.utc).isoformat(timespec="seconds"),
        "line": line,
    }


def read_progress(sweep_dir: str | Path) -> dict[str, Any] | None:
    path = Path(sweep_dir) / PROGRESS_FILE
    try:
        return json.loads(path.read_text())
    except (OSError, json.JSONDecodeError):
        return None


@contextmanager
def _locked(sweep_dir: Path) -> Iterator[None]:
    sweep_dir.mkdir(parents=True, exist_ok=True)
    with open(sweep_dir / LOCK_FILE, "a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # parallel jobs ending together take turns
        yield


def update(sweep_dir: str | Path, **changes: Any) -> dict[str, Any]:
    """Apply `changes` (`jobs` is merged job by job) to the sweep's progress file and rewrite it."""
    sweep_dir = Path(sweep_dir)
    with _locked(sweep_dir):
        state = read_progress(sweep_dir) or {"started": time.time(), "planned": None, "jobs": {}}
        state["jobs"] = state.get("jobs", {}) | changes.pop("jobs", {})
        state = summarise(state | changes)
        atomic_write_json(sweep_dir / PROGRESS_FILE, state)
    return state


def job_status(job_dir: Path, failed: bool) -> str:
    """The status its metrics.json gives (completed, diverged, failed, pruned), else Hydra's outcome."""
    try:
        return str(json.loads((job_dir / "metrics.json").read_text())["status"])
    except (OSError, json.JSONDecodeError, KeyError, TypeError):
        return "failed" if failed else "completed"


class SweepProgress(Callback):
    """Writes `<sweep dir>/progress.json` and prints a progress line as the jobs of a multirun end."""

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        state = {"started": time.time(), "planned": planned_jobs(config), "jobs": {}, "finished": False}
        sweep_dir = Path(str(config.hydra.sweep.dir))
        with _locked(sweep_dir):
            atomic_write_json(sweep_dir / PROGRESS_FILE, summarise(state))

    def on_job_start(self, config: DictConfig, **kwargs: Any) -> None:
        if config.hydra.mode == RunMode.MULTIRUN:
            update(str(config.hydra.sweep.dir), jobs={str(config.hydra.job.num): RUNNING})

    def on_job_end(self, config: DictConfig, job_return: Any = None, **kwargs: Any) -> None:
        if config.hydra.mode != RunMode.MULTIRUN:
            return
        failed = getattr(getattr(job_return, "status", None), "name", "") == "FAILED"
        status = job_status(Path(str(config.hydra.runtime.output_dir)), failed)
        state = update(str(config.hydra.sweep.dir), jobs={str(config.hydra.job.num): status})
        print(state["line"], flush=True)

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        print(update(str(config.hydra.sweep.dir), finished=True)["line"], flush=True)

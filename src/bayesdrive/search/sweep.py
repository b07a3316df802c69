"""The Optuna search loop behind the `optuna` Hydra sweeper: ask, launch jobs, tell, repeat to `n_trials`.

Everything lives in the storage, so a killed run resumes and parallel workers share one study: each trial
is created by `study.ask()` against the shared storage (disjoint numbers), its sampler is seeded from the
trial number (a fixed seed never repeats a configuration across resumes), and a heartbeat lets other
workers re-queue trials of a worker that died.
"""

from __future__ import annotations

import logging
import threading
import time
import warnings
from pathlib import Path
from typing import Any

import hydra
import optuna
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.core.utils import JobReturn
from hydra.errors import CompactHydraException
from omegaconf import DictConfig, OmegaConf
from optuna.trial import Trial, TrialState

from bayesdrive.search import budget, space
from bayesdrive.search.outcome import Outcome, job_dir, outcome
from bayesdrive.search.results import summary, write_summary
from bayesdrive.search.storage import absolute_url, masked, open_storage
from bayesdrive.seeding import derived_seed

log = logging.getLogger(__name__)


class _Heartbeat:
    """Keeps the running trials of this worker alive in the storage while their jobs run."""

    def __init__(self, storage: optuna.storages.BaseStorage, trial_ids: list[int], interval: float) -> None:
        self.storage, self.trial_ids, self.interval = storage, trial_ids, interval
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._beat, daemon=True)

    def _beat(self) -> None:
        while not self._stop.wait(self.interval):
            for trial_id in self.trial_ids:
                self.storage.record_heartbeat(trial_id)

    def __enter__(self) -> _Heartbeat:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join()


class OptunaSearch:
    def __init__(self, settings: DictConfig, sweeper: Any) -> None:
        self.s = settings
        self.sweeper = sweeper  # the Hydra Sweeper: launcher, config loader, batch validation
        self.url = absolute_url(str(settings.storage))
        self.directions = list(settings.directions or [settings.direction])
        seed = settings.sampler.get("seed") if settings.sampler else None
        self.seed = None if seed is None else int(seed)

    # ---- study -------------------------------------------------------------------------------------
    def _sampler(self, number: int | None, search: space.SearchSpace) -> optuna.samplers.BaseSampler:
        """A sampler seeded from the trial number: resumed and parallel runs never replay a sequence."""
        if not self.s.sampler:
            return optuna.samplers.TPESampler()
        kwargs: dict[str, Any] = {}
        if str(self.s.sampler._target_).endswith("GridSampler") and "search_space" not in self.s.sampler:
            kwargs["search_space"] = search.grid()
        if self.seed is not None and number is not None:
            kwargs["seed"] = derived_seed(self.seed, "optuna", number) % 2**32
        return hydra.utils.instantiate(self.s.sampler, **kwargs)

    def _study(self, storage: optuna.storages.BaseStorage, search: space.SearchSpace) -> optuna.Study:
        study = optuna.create_study(
            storage=storage,
            study_name=str(self.s.study_name),
            directions=self.directions,
            sampler=self._sampler(None, search),
            load_if_exists=True,
        )
        found = [d.name.lower() for d in study.directions]
        if found != [str(d).lower() for d in self.directions]:
            raise CompactHydraException(
                f"hydra.sweeper.direction: study {study.study_name!r} in {masked(self.url)} optimises "
                f"{found}, not {self.directions} (choose another study_name)"
            )
        # Jobs build their pruner from here (pruning.py): sweeper and jobs share one definition.
        study.set_user_attr("pruner", OmegaConf.to_container(self.s.pruner, resolve=True))
        return study

    def target(self, search: space.SearchSpace) -> int:
        n_trials = int(self.s.n_trials)
        if self.s.sampler and str(self.s.sampler._target_).endswith("GridSampler"):
            grid_size = 1
            for values in search.grid().values():
                grid_size *= len(values)
            n_trials = min(n_trials, grid_size)
        return n_trials

    # ---- one trial -----------------------------------------------------------------------------------
    def _ask(self, study: optuna.Study, search: space.SearchSpace, n_trials: int) -> Trial | None:
        trial = study.ask()
        self.storage.record_heartbeat(trial._trial_id)  # a worker killed from here on leaves a stale trial
        if budget.is_surplus(study, trial.number, n_trials):
            trial.set_user_attr(budget.SURPLUS, True)
            study.tell(trial, state=TrialState.FAIL)
            return None
        study.sampler = self._sampler(trial.number, search)
        for name, dist in search.distributions.items():
            space.suggest(trial, name, dist)
        return trial

    def _overrides(self, trial: Trial, search: space.SearchSpace) -> list[str]:
        params = [space.override(name, value) for name, value in trial.params.items()]
        job = [
            space.override("++trial.storage", self.url),
            space.override("++trial.study_name", str(self.s.study_name)),
            f"++trial.number={trial.number}",
        ]
        return [*search.fixed, *params, *job]

    def _tell(self, study: optuna.Study, trial: Trial, ret: JobReturn) -> Outcome:
        result = outcome(ret, len(self.directions))
        folder = job_dir(ret)
        if folder is not None:
            trial.set_user_attr("job_dir", str(folder))
        if result.error:
            trial.set_user_attr("error", result.error)
        told = study.tell(trial, result.values, state=result.state)
        log.info(f"trial {trial.number}: {told.state.name} {told.values or ''} {result.error or ''}".rstrip())
        return result

    def _probe(self, search: space.SearchSpace) -> None:
        """Compose one job config before touching the study: a wrong key fails fast, naming itself."""
        values = {
            n: d.choices[0] if hasattr(d, "choices") else d.low for n, d in search.distributions.items()
        }
        self.sweeper.validate_batch_is_legal(
            [[*search.fixed, *(space.override(k, v) for k, v in values.items())]]
        )

    # ---- the loop ------------------------------------------------------------------------------------
    def run(self, arguments: list[str], sweep_dir: Path) -> dict[str, Any]:
        with warnings.catch_warnings():  # heartbeats are kept by _Heartbeat, outside Study.optimize
            warnings.filterwarnings("ignore", "Heartbeat of storage is supposed", UserWarning)
            warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
            return self._run(arguments, sweep_dir)

    def _run(self, arguments: list[str], sweep_dir: Path) -> dict[str, Any]:
        parser = OverridesParser.create(config_loader=self.sweeper.hydra_context.config_loader)
        params = {str(k): str(v) for k, v in (self.s.params or {}).items()}
        search = space.parse(params, arguments, parser)
        self._probe(search)
        n_trials = self.target(search)
        self.storage = storage = open_storage(
            self.url, int(self.s.heartbeat_interval), self.s.grace_period, self.s.max_retry
        )
        study = self._study(storage, search)
        log.info(f"study {study.study_name!r} in {masked(self.url)}: target {n_trials} trials")

        job_idx = told = failed = 0
        last_error: str | None = None
        while True:
            optuna.storages.fail_stale_trials(study)
            n = min(int(self.s.n_jobs), budget.available(study, n_trials))
            if n == 0:
                if budget.running(study) == 0:
                    break
                time.sleep(float(self.s.heartbeat_interval))  # other workers' trials: wait, retry if they die
                continue
            trials = [t for t in (self._ask(study, search, n_trials) for _ in range(n)) if t is not None]
            if not trials:
                continue
            batch = [self._overrides(t, search) for t in trials]
            with _Heartbeat(storage, [t._trial_id for t in trials], float(self.s.heartbeat_interval)):
                returns = self.sweeper.launcher.launch(batch, initial_job_idx=job_idx)
            job_idx += len(batch)
            for trial, ret in zip(trials, returns, strict=True):
                result = self._tell(study, trial, ret)
                told += 1
                if result.state == TrialState.FAIL:
                    failed, last_error = failed + 1, result.error
            if failed and failed / told > float(self.s.max_failure_rate):
                raise CompactHydraException(
                    f"{failed} of {told} trials failed, above hydra.sweeper.max_failure_rate="
                    f"{self.s.max_failure_rate}; last error: {last_error}"
                )
        result = summary(study, n_trials, masked(self.url))
        path = write_summary(sweep_dir, result)
        log.info(f"results: {path}")
        return result

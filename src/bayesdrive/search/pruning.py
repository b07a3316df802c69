"""Lightning callback: report the objective per epoch to the job's Optuna trial, stop when the pruner says so.

The job reaches its trial through the storage, by study name and trial number (the sweeper passes them as
`trial.*`); the pruner comes from the study's `pruner` user attr, so sweeper and jobs share one definition.
"""

from __future__ import annotations

import logging
from typing import Any

import hydra
import lightning.pytorch as pl
import optuna
from lightning.pytorch.trainer.states import TrainerFn

from bayesdrive.search.storage import open_storage

log = logging.getLogger(__name__)


def open_trial(storage: str, study_name: str, number: int) -> optuna.Trial | None:
    """The live trial `number` of `study_name`; None when it cannot be pruned (finished, multi-objective)."""
    backend = open_storage(storage)
    study_id = backend.get_study_id_from_name(study_name)
    trial_id = backend.get_trial_id_from_study_id_trial_number(study_id, number)
    study = optuna.load_study(study_name=study_name, storage=backend)
    if len(study.directions) > 1:
        log.info("multi-objective study: intermediate values are not reported (Optuna cannot prune them)")
        return None
    if backend.get_trial(trial_id).state.is_finished():
        log.warning(f"trial {number} of {study_name!r} is already finished: not reporting to it")
        return None
    pruner = study.user_attrs.get("pruner")
    study.pruner = hydra.utils.instantiate(pruner) if pruner else optuna.pruners.NopPruner()  # null: never
    return optuna.Trial(study, trial_id)


class OptunaPruning(pl.Callback):
    """Reports `monitor` (the job's optimized metric, e.g. `val/rmse`) after each epoch's validation, so a
    pruned trial's value is in the objective's units and the pruner compares it in the study's direction."""

    def __init__(self, storage: str, study_name: str, number: int, monitor: Any = "val/loss") -> None:
        self.trial = open_trial(storage, study_name, number)
        self.monitor = str(monitor)

    def on_validation_end(self, trainer: pl.Trainer, pl_module: pl.LightningModule) -> None:
        if trainer.state.fn != TrainerFn.FITTING or trainer.sanity_checking or self.trial is None:
            return
        value = trainer.callback_metrics.get(self.monitor)
        if value is None:
            log.warning(
                f"{self.monitor} is not logged during fit: trial {self.trial.number} cannot be pruned"
            )
            self.trial = None
            return
        epoch = trainer.current_epoch
        prune = False
        if trainer.is_global_zero:
            self.trial.report(float(value), step=epoch)
            prune = self.trial.should_prune()
        if trainer.strategy.broadcast(prune):
            raise optuna.TrialPruned(f"pruned at epoch {epoch} with {self.monitor}={float(value):.4g}")

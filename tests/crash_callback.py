"""A callback that kills a run at the start of a chosen epoch, to test resuming."""

import os
import time
from pathlib import Path

import lightning.pytorch as pl
from hydra.experimental.callback import Callback


class CrashAtEpoch(pl.Callback):
    def __init__(self, epoch: int) -> None:
        self.epoch = epoch

    def on_train_epoch_start(self, trainer: pl.Trainer, pl_module: pl.LightningModule) -> None:
        if trainer.current_epoch == self.epoch:
            raise RuntimeError(f"simulated crash at epoch {self.epoch}")


class WaitForSignalAtEpoch(pl.Callback):
    """At the start of `epoch`, in a job's first run only (SLURM_RESTART_COUNT unset or 0): touch `marker` and
    wait up to `wait_s` for the cluster to signal the job (a requeued run passes straight through)."""

    def __init__(self, epoch: int, marker: str, wait_s: float = 600.0) -> None:
        self.epoch, self.marker, self.wait_s = epoch, marker, wait_s

    def on_train_epoch_start(self, trainer: pl.Trainer, pl_module: pl.LightningModule) -> None:
        if trainer.current_epoch != self.epoch or int(os.environ.get("SLURM_RESTART_COUNT", "0")):
            return
        Path(self.marker).touch()
        deadline = time.monotonic() + self.wait_s
        while time.monotonic() < deadline:  # the signal handler checkpoints, requeues and exits from here
            time.sleep(0.2)
        raise RuntimeError(f"no signal within {self.wait_s} s")


class SlowBatches(pl.Callback):
    """From the start of `epoch` of fit, or in the validation (test) pass after fit with
    `stage=validate` (`test`): touch `marker`, then take `batch_s` longer over every batch, so a signal
    sent once `marker` exists arrives during a batch of that phase. A run that finds `marker` already
    there (a resumed or requeued one) runs at full speed."""

    def __init__(self, marker: str, stage: str = "fit", epoch: int = 0, batch_s: float = 0.5) -> None:
        self.marker, self.stage, self.epoch, self.batch_s = marker, stage, epoch, batch_s
        self.armed = not Path(marker).exists()

    def _slow(self, trainer: pl.Trainer) -> None:
        stage = trainer.state.fn
        if self.armed and stage == self.stage and (stage != "fit" or trainer.current_epoch >= self.epoch):
            Path(self.marker).touch()
            time.sleep(self.batch_s)

    def on_train_batch_end(self, trainer: pl.Trainer, *args: object, **kwargs: object) -> None:
        self._slow(trainer)

    def on_validation_batch_start(self, trainer: pl.Trainer, *args: object, **kwargs: object) -> None:
        self._slow(trainer)

    def on_test_batch_start(self, trainer: pl.Trainer, *args: object, **kwargs: object) -> None:
        self._slow(trainer)


class PauseAfterJob(Callback):
    """A Hydra callback: after a multirun's first job, touch `marker` and pause `pause_s`, so a signal
    sent once `marker` exists arrives between jobs (a resumed sweep, finding `marker`, does not pause)."""

    def __init__(self, marker: str, pause_s: float = 30.0) -> None:
        self.marker, self.pause_s = marker, pause_s
        self.armed = not Path(marker).exists()

    def on_job_end(self, *args: object, **kwargs: object) -> None:
        if self.armed:
            self.armed = False
            Path(self.marker).touch()
            time.sleep(self.pause_s)

"""A callback that kills a run at the start of a chosen epoch, to test resuming."""

import os
import time
from pathlib import Path

import lightning.pytorch as pl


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

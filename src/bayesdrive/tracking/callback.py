"""Lightning callback and end-of-job hook that put a job's config, figures, tables and summary into W&B.

Scalars (step and epoch losses, every split metric) reach W&B through the `WandbLogger` itself; this adds
what a logger cannot see: the resolved config, the per-frame evaluation (figures, predictions table) and
the job record. Only global rank 0 logs. Each job finishes its own run, so the jobs of a multirun in one
process get one run each.
"""

from __future__ import annotations

from typing import Any

import lightning.pytorch as pl
from lightning.pytorch.callbacks import Callback
from lightning.pytorch.loggers import WandbLogger


def wandb_loggers(trainer: pl.Trainer) -> list[WandbLogger]:
    return [lg for lg in trainer.loggers if isinstance(lg, WandbLogger)]


def _frame_tags(trainer: pl.Trainer) -> dict[str, Any] | None:
    frames = getattr(getattr(trainer, "datamodule", None), "frames", None)
    return getattr(frames, "tags", None) or None


class WandbTracking(Callback):
    """Logs the resolved config once, and after every `validate`/`test` the split's figures and a table.

    `table_rows`: frames per predictions table (a seeded sample); `figures`: draw the figures at all.
    """

    def __init__(self, figures: bool = True, table_rows: int = 200, dpi: int = 100) -> None:
        self.figures, self.table_rows, self.dpi = figures, int(table_rows), int(dpi)
        self._config_logged = False

    def setup(self, trainer: pl.Trainer, pl_module: pl.LightningModule, stage: str) -> None:
        config = getattr(pl_module, "run_config", None)
        if self._config_logged or not trainer.is_global_zero or not config:
            return
        for lg in wandb_loggers(trainer):
            lg.experiment.config.update(config, allow_val_change=True)
        self._config_logged = True

    def on_validation_end(self, trainer: pl.Trainer, pl_module: pl.LightningModule) -> None:
        if trainer.state.fn != "fit" and not trainer.sanity_checking:
            self.log_evaluation(trainer, pl_module, "val")

    def on_test_end(self, trainer: pl.Trainer, pl_module: pl.LightningModule) -> None:
        self.log_evaluation(trainer, pl_module, "test")

    def on_exception(
        self, trainer: pl.Trainer, pl_module: pl.LightningModule, exception: BaseException
    ) -> None:
        finish_runs(trainer, None, exit_code=1)

    def log_evaluation(self, trainer: pl.Trainer, pl_module: pl.LightningModule, split: str) -> None:
        """Figures as images and the predictions table of the split's latest MC-dropout evaluation."""
        result = getattr(pl_module, "results", {}).get(split)
        loggers = wandb_loggers(trainer)
        if not trainer.is_global_zero or not loggers or not result or not len(result["arrays"]["index"]):
            return
        import wandb

        from bayesdrive.tracking.media import TABLE_COLUMNS, evaluation_figures, figure_image, prediction_rows

        payload: dict[str, Any] = {"trainer/global_step": trainer.global_step}
        if self.figures:
            for key, fig in evaluation_figures(result["arrays"], result["curves"], split).items():
                payload[f"{split}/figures/{key}"] = wandb.Image(figure_image(fig, self.dpi))
        if self.table_rows > 0:
            seed = int(getattr(pl_module, "seed", 0))
            rows = prediction_rows(result["arrays"], self.table_rows, seed, _frame_tags(trainer))
            payload[f"{split}/predictions"] = wandb.Table(columns=list(TABLE_COLUMNS), data=rows)
        for lg in loggers:
            lg.experiment.log(payload)


def record_summary(record: dict[str, Any]) -> dict[str, Any]:
    """The job record as flat W&B summary keys: split metrics, baselines, convergence scalars, status."""
    out: dict[str, Any] = {
        k: record[k] for k in ("status", "seed", "config_hash", "runtime_s") if k in record
    }
    for split in ("val", "test"):
        out |= {f"{split}/{k}": v for k, v in (record.get(split) or {}).items() if v is not None}
    for split, values in (record.get("baselines") or {}).items():
        out |= {f"baselines/{split}/{k}": v for k, v in values.items() if v is not None}
    conv = record.get("convergence") or {}
    out |= {f"convergence/{k}": v for k, v in conv.items() if v is not None and not isinstance(v, list)}
    return out


def finish_runs(trainer: pl.Trainer, record: dict[str, Any] | None, exit_code: int = 0) -> None:
    """Write the record into each W&B run's summary, log the loss curves, and finish the run."""
    loggers = [
        lg
        for lg in wandb_loggers(trainer)
        if lg._experiment is not None and not getattr(lg._experiment, "_is_finished", False)
    ]
    if not trainer.is_global_zero or not loggers:
        return
    import wandb

    from bayesdrive.figures import loss_curves
    from bayesdrive.tracking.media import figure_image

    payload: dict[str, Any] = {}
    conv = (record or {}).get("convergence") or {}
    if conv.get("val_loss"):
        fig = loss_curves({"": {"train_loss": conv.get("train_loss") or [], "val_loss": conv["val_loss"]}})
        payload["figures/loss_curves"] = wandb.Image(figure_image(fig))
    for lg in loggers:
        run = lg.experiment
        if payload:
            run.log(payload)
        if record is not None:
            run.summary.update(record_summary(record))
        run.finish(exit_code=exit_code)

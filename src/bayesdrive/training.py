"""One training job: build from the config, fit, evaluate with MC dropout, write `metrics.json`."""

from __future__ import annotations

import logging
import time
from pathlib import Path
from typing import Any

import hydra
import lightning.pytorch as pl
import numpy as np
from lightning.pytorch.callbacks import ModelCheckpoint
from omegaconf import DictConfig, OmegaConf

from bayesdrive.config import validate
from bayesdrive.metrics import convergence_summary
from bayesdrive.models import SteeringModule
from bayesdrive.records import atomic_write_json, job_record
from bayesdrive.report import print_summary

log = logging.getLogger(__name__)


def _instantiate_all(section: DictConfig | None) -> list[Any]:
    if not section:
        return []
    return [hydra.utils.instantiate(c) for c in section.values() if c is not None and "_target_" in c]


def _best_checkpoint(trainer: pl.Trainer) -> str | None:
    for cb in trainer.checkpoint_callbacks:
        if isinstance(cb, ModelCheckpoint) and (cb.best_model_path or cb.last_model_path):
            return cb.best_model_path or cb.last_model_path
    return None


def _save_predictions(output_dir: Path, results: dict[str, dict[str, Any]]) -> None:
    folder = output_dir / "predictions"
    folder.mkdir(parents=True, exist_ok=True)
    for split, result in results.items():
        np.savez(folder / f"{split}.npz", **result["arrays"])


def train(cfg: DictConfig) -> dict[str, Any]:
    """Run the job described by `cfg`; returns the record written to `metrics.json`."""
    validate(cfg)
    output_dir = Path(cfg.paths.output_dir)
    started = time.time()
    pl.seed_everything(cfg.seed, workers=True)

    datamodule = hydra.utils.instantiate(cfg.data)
    model: SteeringModule = hydra.utils.instantiate(cfg.model)
    model.set_label_statistics(*datamodule.train_label_stats())
    model.run_config = OmegaConf.to_container(cfg, resolve=True)  # type: ignore[assignment]
    trainer: pl.Trainer = hydra.utils.instantiate(
        cfg.trainer, callbacks=_instantiate_all(cfg.get("callbacks")), logger=_instantiate_all(cfg.get("logger"))
        or False
    )

    status = "completed"
    ckpt = cfg.ckpt_path
    if cfg.train:
        trainer.fit(model, datamodule=datamodule, ckpt_path=ckpt)
        status = "diverged" if model.diverged else status
        ckpt = _best_checkpoint(trainer)
    if status == "completed":
        trainer.validate(model, datamodule=datamodule, ckpt_path=ckpt, verbose=False)
        if cfg.test:
            trainer.test(model, datamodule=datamodule, ckpt_path=ckpt or None, verbose=False)

    results = model.results
    reference = (results.get("val") or {}).get("baselines", {}).get("rmse_zero")
    record = job_record(
        cfg,
        status,
        dropout=cfg.dropout.kind,
        val=(results.get("val") or {}).get("metrics", {}),
        test=(results.get("test") or {}).get("metrics", {}),
        baselines={split: r["baselines"] for split, r in results.items()},
        convergence=convergence_summary(model.history["val_loss"], (reference or 0.0) ** 2)
        | {"epochs": len(model.history["val_loss"]), **model.history},
        curves={split: r["curves"] for split, r in results.items()},
        runtime_s=round(time.time() - started, 2),
        checkpoint=ckpt,
    )
    if trainer.is_global_zero:
        _save_predictions(output_dir, results)
        atomic_write_json(output_dir / "metrics.json", record)
        print_summary(record)
    return record


def metric_value(record: dict[str, Any], name: str) -> float | None:
    """`val/rmse` -> record['val']['rmse']; None for a missing or null metric."""
    section, _, key = name.partition("/")
    value = record.get(section, {}).get(key)
    return None if value is None else float(value)

"""Novelty scores of a draw's frames: the checkpoint's scorer, or one fitted here on its training frames."""

from __future__ import annotations

import logging
from typing import Any

import numpy as np
from omegaconf import DictConfig, OmegaConf

from bayesdrive.data.datamodule import DrivingDataModule
from bayesdrive.metrics.conditions import alarm_summary
from bayesdrive.models import SteeringModule
from bayesdrive.models.predictor import Predictor
from bayesdrive.novelty import NoveltyConfig, NoveltyScorer, check_layers, fit_novelty, loader_features
from bayesdrive.novelty.scorer import variance_columns

log = logging.getLogger(__name__)


def checkpoint_scorer(
    module: SteeringModule, cfg: DictConfig, own: DrivingDataModule
) -> tuple[NoveltyScorer | None, dict[str, Any] | None]:
    """The checkpoint's scorer; for one saved without, fitted on the training and validation frames of
    `own` (its own data's module) with `cfg.novelty` (not written back). (None, None) with novelty=none."""
    settings: NoveltyConfig = OmegaConf.to_object(cfg.novelty)  # type: ignore[assignment]
    if not settings.enabled:
        return None, None
    if module.novelty is not None:
        return module.novelty, {"fitted": "checkpoint"}
    check_layers(module.net, settings.layers)
    train, _ = loader_features(module.net, own.eval_dataloader("train"), settings.layers)
    val, _ = loader_features(module.net, own.eval_dataloader("val"), settings.layers)
    scorer, fit = fit_novelty(settings, train, val, int(module.run_config.get("seed", 0)))  # type: ignore[union-attr]
    log.info(
        "novelty: the checkpoint holds no scorer; fitted one on its %d training frames", fit["train_frames"]
    )
    return scorer, {"fitted": "evaluate"} | fit


def split_columns(
    predictor: Predictor,
    datamodule: DrivingDataModule,
    split: str,
    var: np.ndarray,
    val_var: np.ndarray | None,
) -> dict[str, np.ndarray]:
    """`novelty_*` columns of the split's frames in the draw's order (`split_frames`' loader order)."""
    scorer = predictor.novelty
    if scorer is None:
        return {}
    features, _ = loader_features(predictor.net, datamodule.eval_dataloader(split), scorer.settings.layers)
    columns = scorer.columns(features)
    return columns | ({} if val_var is None else variance_columns(val_var, var))


def alarms(
    frames: dict[str, np.ndarray],
    familiar: np.ndarray,
    calibration: dict[str, np.ndarray] | None,
    delta: float,
) -> dict[str, Any] | None:
    """`alarm_summary` of the split; badly predicted = |error| above the validation frames' 95th pct."""
    if calibration is None or not any(k.startswith("novelty_p_") for k in frames):
        return None
    bad_error = float(np.quantile(np.abs(calibration["target"] - calibration["mean"]), 0.95))
    return {"bad_error": bad_error} | alarm_summary(frames, familiar, bad_error, delta)

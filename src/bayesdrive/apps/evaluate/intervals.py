"""Conformal intervals of a draw along its drives, calibrated on the checkpoint's validation frames."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from omegaconf import DictConfig, OmegaConf

from bayesdrive.apps.evaluate.draws import Draw
from bayesdrive.conformal import ConformalConfig, conformal_split
from bayesdrive.errors import ConfigError
from bayesdrive.models.predictor import Predictor


def frame_predictions(
    draw: Draw, predictor: Predictor, calibration: dict[str, np.ndarray] | None, cfg: DictConfig, ckpt: Path
) -> tuple[dict[str, np.ndarray], dict[str, Any] | None]:
    """(per-frame predictions of the split, the `conformal` summary or None for conformal=none).

    The predictions hold the frame index, drive, time, target, mean and recalibrated variance, and with a
    tracker its half-width and hit per level; `calibration` is the checkpoint's stored validation frames.
    """
    mean, raw = draw.predictive(predictor)
    frames = {
        "index": draw.index,
        "drive": np.asarray(draw.drive).astype(str),
        "time_s": draw.time_s,
        "target": draw.target,
        "mean": mean,
        "var": predictor.recalibration.variance(raw),
    }
    settings: ConformalConfig = OmegaConf.to_object(cfg)  # type: ignore[assignment]
    if settings.kind == "none":
        return frames, None
    if calibration is None:
        raise ConfigError(
            f"ckpt: {ckpt} holds no validation predictions to calibrate conformal intervals on (saved "
            "before checkpoints kept them): retrain it, or evaluate with conformal=none"
        )
    arrays, summary = conformal_split(settings, frames, calibration)
    return frames | arrays, summary

"""Evaluate trained checkpoints over a grid of T and kappa without retraining.

One MC draw of T_max samples per checkpoint gives the metrics for every T <= T_max as prefixes of the
same samples. Samples are drawn in blocks of `mc.block` passes, each block seeded from (seed, split,
batch, block), so the first t samples of any draw are the same whatever T_max was asked for: a draw can
be cached (keyed by checkpoint content, data, split, seed and sampler settings) and later extended.
With `corruption=<name>` the evaluated frames (own or other logs) are corrupted as the camera would see
them; the novelty scorer's fit and the own test frames other logs are compared with stay clean.

`draws` holds the draw and its cache, `curves` the metrics over T and kappa, `intervals` the per-frame
predictions and their conformal intervals along the drive, `outputs` the files;
checkpoint discovery is `bayesdrive.models.checkpoints.find_checkpoints`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from omegaconf import DictConfig, OmegaConf

from bayesdrive.apps.evaluate.curves import (
    human_commands,
    kappa_curve,
    other_logs_ood,
    prefix_metrics,
    t_grid,
)
from bayesdrive.apps.evaluate.draws import (
    Draw,
    cached_draw,
    check_frames_feed,
    checkpoint_data,
    other_logs_data,
    sampler_settings,
)
from bayesdrive.apps.evaluate.intervals import frame_predictions
from bayesdrive.apps.evaluate.novelty import alarms, checkpoint_scorer, split_columns
from bayesdrive.apps.evaluate.outputs import write_outputs
from bayesdrive.config import validate_evaluate
from bayesdrive.control.humans import build_human
from bayesdrive.data.corruptions import as_corruption, with_corruption
from bayesdrive.data.datamodule import DrivingDataModule, build_datamodule
from bayesdrive.errors import unwrapped_input_errors
from bayesdrive.mc.sampling import SamplerConfig
from bayesdrive.metrics.conditions import ood_summary
from bayesdrive.metrics.uncertainty import rmse_zero
from bayesdrive.models.checkpoints import find_checkpoints, job_dir_of, load_module

__all__ = ["evaluate", "evaluate_checkpoint", "write_outputs"]


def evaluate_checkpoint(ckpt: Path, cfg: DictConfig) -> dict[str, Any]:
    module = load_module(ckpt)
    mc: SamplerConfig = OmegaConf.to_object(cfg.mc)  # type: ignore[assignment]
    predictor = module.predictor_with(mc)
    own = checkpoint_data(module, cfg)
    own_frames = cfg.get("data") is None  # the checkpoint's own frames, corrupted or not
    data = with_corruption(own if own_frames else other_logs_data(module, cfg), evaluated_corruption(cfg))
    corruption = as_corruption(cfg.corruption)
    # one data module per data config, built once: every build reads its frame cache again
    own_dm = build_datamodule(own)
    data_dm = own_dm if data is own else build_datamodule(data)
    if not own_frames:
        check_frames_feed(data_dm, ckpt, data)
    draw = cached_draw(predictor, ckpt, cfg, data, str(cfg.split), data_dm)
    grid = t_grid(cfg.mc.t_grid, int(cfg.mc.samples))
    run = module.run_config or {}
    job = job_dir_of(ckpt)
    u_human = human_commands(draw, build_human(cfg.human), int(cfg.seed))

    def own_test() -> Draw:
        return cached_draw(predictor, ckpt, cfg, own, "test", own_dm)

    frames, conformal = frame_predictions(draw, predictor, module.calibration, cfg.conformal, ckpt)
    predictor.novelty, novelty_fit = checkpoint_scorer(module, cfg, own_dm)
    val_var = None if module.calibration is None else module.calibration["var"]
    frames |= split_columns(predictor, data_dm, str(cfg.split), frames["var"], val_var)

    def own_test_columns(test: Draw) -> dict[str, np.ndarray]:
        var = predictor.recalibration.variance(test.predictive(predictor)[1])
        return split_columns(predictor, own_dm, "test", var, val_var)

    heldout = own_heldout(own_dm) if own_frames else None
    familiar = np.zeros(len(draw.index), bool) if heldout is None else ~heldout[draw.index]
    delta = predictor.novelty.settings.delta if predictor.novelty else 0.05
    return {
        "checkpoint": str(ckpt.resolve()),
        "job_dir": str(job) if job else None,
        "method": predictor.method.name,
        "dropout": run.get("dropout", {}).get("kind"),
        "run_seed": run.get("seed"),
        "data": None if own_frames else {"source": data["source"].get("name"), "root": data.get("root")},
        "corruption": None if corruption is None else corruption.spec(),
        "samples_drawn": draw.passes,
        "sampler": sampler_settings(predictor, cfg),
        "tau_inv": predictor.recalibration.tau_inv,
        "rmse_zero": rmse_zero(draw.target),
        "t": {"grid": grid, "metrics": prefix_metrics(draw, grid, predictor)},
        "kappa": kappa_curve(draw, [float(k) for k in cfg.kappa], u_human, predictor),
        "ood": other_logs_ood(draw, own_test(), predictor, frames, own_test_columns)
        if heldout is None
        else heldout_ood(frames, heldout),
        "novelty": None
        if novelty_fit is None
        else {"fit": novelty_fit, "alarms": alarms(frames, familiar, module.calibration, delta)},
        "conformal": conformal,
        "frames": frames,  # per-frame predictions: write_outputs puts them in predictions/, not the JSON
    }


def evaluated_corruption(cfg: DictConfig) -> dict[str, Any] | None:
    """`cfg.corruption`, acting on the evaluated split's frames only (decoding the rest as recorded)."""
    corruption = as_corruption(cfg.corruption)
    if corruption is None:
        return None
    if cfg.split != "all" and corruption.splits is None:
        corruption.splits = [str(cfg.split)]
    return corruption.spec()


def own_heldout(own: DrivingDataModule) -> np.ndarray:
    """Per frame of the checkpoint's own data (`own`, its module): of a condition its training held out."""
    frames = own.load_frames()
    return np.zeros(len(frames.labels), bool) if own.heldout is None else own.heldout


def heldout_ood(frames: dict[str, np.ndarray], heldout: np.ndarray) -> dict[str, Any] | None:
    """On the checkpoint's own split: how well each score flags the conditions its training held out."""
    return ood_summary(frames, heldout) if heldout[frames["index"]].any() else None


@unwrapped_input_errors()
def evaluate(cfg: DictConfig) -> dict[str, Any]:
    """Evaluate every checkpoint `cfg.ckpt` names; the record written to `evaluation.json`."""
    validate_evaluate(cfg)
    checkpoints = find_checkpoints(cfg.ckpt)
    settings = OmegaConf.to_container(cfg, resolve=True)
    assert isinstance(settings, dict)
    settings.pop("paths", None)
    return {
        "status": "completed",
        "split": cfg.split,
        "seed": int(cfg.seed),
        "samples": int(cfg.mc.samples),
        "human": dict(cfg.human),
        "settings": settings,
        "checkpoints": [evaluate_checkpoint(c, cfg) for c in checkpoints],
    }

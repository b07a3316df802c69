"""Rebuild a trained SteeringModule, or its Predictor, from a checkpoint alone (its run config inside it)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import hydra
import numpy as np
import torch
from omegaconf import OmegaConf

from bayesdrive.config import upgrade_run_config
from bayesdrive.errors import ConfigError
from bayesdrive.mc.sampling import SamplerConfig
from bayesdrive.metrics.recalibration import Recalibration
from bayesdrive.models import SteeringModule
from bayesdrive.models.module import calibration_state
from bayesdrive.models.predictor import Predictor
from bayesdrive.novelty import NoveltyScorer
from bayesdrive.records import atomic_write, read_record


def checkpoint_config(path: str | os.PathLike) -> dict[str, Any]:
    """The run config saved in the checkpoint, its renamed keys under their new names (an old run's too)."""
    state = torch.load(path, map_location="cpu", weights_only=True)
    config = state.get("bayesdrive", {}).get("config")
    if not config:
        raise ConfigError(f"ckpt: checkpoint {path} holds no bayesdrive run config")
    return upgrade_run_config(config)


def load_module(path: str | os.PathLike, map_location: str = "cpu") -> SteeringModule:
    """The module with its trained weights, fitted tau and training history, in eval mode."""
    cfg = OmegaConf.create(checkpoint_config(path))
    module: SteeringModule = hydra.utils.instantiate(cfg.model)
    state = torch.load(path, map_location=map_location, weights_only=True)
    module.load_state_dict(state["state_dict"])
    module.on_load_checkpoint(state)
    return module.eval()


def load_predictor(
    path: str | os.PathLike, mc: SamplerConfig | None = None, map_location: str = "cpu"
) -> Predictor:
    """The checkpoint's predictive: its network, label scale and variance map; sampler settings `mc`, else
    the run's own."""
    module = load_module(path, map_location)
    return module.predictor_with(mc or module.mc)


def store_recalibration(
    path: str | os.PathLike, recalibration: Recalibration, calibration: dict[str, Any] | None = None
) -> None:
    """Put the map fitted on the final validation into the checkpoint, for evaluate, drive and export, and
    the validation predictions (`calibration_frames`) that calibrate conformal intervals anywhere."""
    state = torch.load(path, map_location="cpu", weights_only=True)
    state.setdefault("bayesdrive", {})["recalibration"] = recalibration.params()
    state["bayesdrive"]["tau_inv"] = recalibration.tau_inv
    if calibration is not None:
        state["bayesdrive"]["calibration"] = calibration_state(calibration)
    atomic_write(path, lambda f: torch.save(state, f))


def store_novelty(path: str | os.PathLike, scorer: NoveltyScorer) -> None:
    """Put the novelty scorer fitted after training into the checkpoint, for evaluate, drive and export."""
    state = torch.load(path, map_location="cpu", weights_only=True)
    state.setdefault("bayesdrive", {})["novelty"] = scorer.state()
    atomic_write(path, lambda f: torch.save(state, f))


def calibration_frames(arrays: dict[str, Any], frames: Any) -> dict[str, Any]:
    """A split's predictions (training's `results[split]["arrays"]`) with each frame's drive and time."""
    index = np.asarray(arrays["index"], dtype=np.int64)
    return {k: np.asarray(arrays[k], dtype=np.float64) for k in ("target", "mean", "var")} | {
        "drive": np.asarray(frames.drive[index]).astype(str),
        "time_s": np.asarray(frames.time_s[index], dtype=np.float64),
    }


# ---- discovery: which checkpoints a path names -------------------------------------------------
def find_checkpoints(path: str | os.PathLike) -> list[Path]:
    """A .ckpt file; a job dir (its metrics.json names the best checkpoint); or a sweep dir (every job)."""
    path = Path(path)
    if path.is_file():
        return [path]
    if not path.is_dir():
        raise ConfigError(f"ckpt: no checkpoint file or directory at {path}")
    found = []
    for record_path in sorted(path.rglob("metrics.json"), key=_job_order):
        record = read_record(record_path)
        ckpt = record.get("checkpoint")
        if record.get("status") == "completed" and ckpt and Path(ckpt).is_file():
            found.append(Path(ckpt))
    if not found:
        found = sorted(path.rglob("*.ckpt"))
    if not found:
        raise ConfigError(f"ckpt: no checkpoint under {path} (jobs need a checkpoint callback)")
    return found


def _job_order(path: Path) -> tuple:
    return tuple(int(p) if p.isdigit() else p for p in path.parts)


def job_dir_of(ckpt: Path) -> Path | None:
    """The training job folder holding `ckpt` (the nearest parent with metrics.json), if any."""
    for parent in ckpt.resolve().parents:
        if (parent / "metrics.json").is_file():
            return parent
    return None

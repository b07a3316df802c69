"""One training job: build from the config, fit, evaluate with MC dropout, write `metrics.json`."""

from __future__ import annotations

import contextlib
import importlib
import logging
import time
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import hydra
import lightning.pytorch as pl
import numpy as np
import optuna
import torch
from lightning.pytorch.callbacks import LearningRateMonitor, ModelCheckpoint
from omegaconf import DictConfig, OmegaConf

from bayesdrive import stopping
from bayesdrive.apps.summary import print_summary
from bayesdrive.config import validate
from bayesdrive.conformal import ConformalConfig, conformal_split
from bayesdrive.conformal.summary import check_window
from bayesdrive.data.datamodule import build_datamodule
from bayesdrive.data.report import data_sections
from bayesdrive.distributed import is_rank_zero
from bayesdrive.errors import input_error
from bayesdrive.figures import conformal_figure
from bayesdrive.mc.sampling import resolve_precision
from bayesdrive.methods import MCDropout, Method
from bayesdrive.metrics import convergence_summary
from bayesdrive.metrics.conditions import alarm_summary
from bayesdrive.models import SteeringModule
from bayesdrive.models.checkpoints import calibration_frames, store_novelty, store_recalibration
from bayesdrive.novelty import NoveltyConfig, check_layers, fit_novelty, loader_features
from bayesdrive.novelty.scorer import variance_columns
from bayesdrive.records import atomic_write, atomic_write_json, config_hash, job_record, read_record
from bayesdrive.tracking import finish_runs

log = logging.getLogger(__name__)


def _instantiate_all(section: DictConfig | None) -> list[Any]:
    if not section:
        return []
    return [hydra.utils.instantiate(c) for c in section.values() if c is not None and "_target_" in c]


def trainer_precision(precision: str, accelerator: str) -> str:
    """Lightning's precision for `trainer.precision`; `auto` follows `mc.precision=auto`'s choice.

    bf16 autocast where the device has fast bf16 (CPUs with AMX/avx512-bf16, Ampere+ GPUs: no loss
    scaling needed), fp16 with loss scaling on older GPUs (V100), fp32 elsewhere.
    """
    if precision != "auto":
        return precision
    cuda = accelerator in ("gpu", "cuda") or (accelerator == "auto" and torch.cuda.is_available())
    dtype = resolve_precision("auto", torch.device("cuda" if cuda else "cpu"))
    return {torch.bfloat16: "bf16-mixed", torch.float16: "16-mixed"}.get(dtype, "32-true")  # type: ignore[arg-type]


def _best_checkpoint(trainer: pl.Trainer) -> str | None:
    for cb in trainer.checkpoint_callbacks:
        if isinstance(cb, ModelCheckpoint) and (cb.best_model_path or cb.last_model_path):
            return cb.best_model_path or cb.last_model_path
    return None


def _save_predictions(output_dir: Path, results: dict[str, dict[str, Any]]) -> None:
    folder = output_dir / "predictions"
    folder.mkdir(parents=True, exist_ok=True)
    for split, result in results.items():  # atomic: `analysis ensemble` may be reading them back
        atomic_write(folder / f"{split}.npz", lambda f, arrays=result["arrays"]: np.savez(f, **arrays))


# The one place that maps an exception escaping a job to the status its record gets; anything else is
# "failed". Extend it with more specific classes first (isinstance, first match wins).
FAILURE_STATUSES: list[tuple[type[BaseException], str]] = [(optuna.TrialPruned, "pruned")]


def _trial_callbacks(cfg: DictConfig) -> list[pl.Callback]:
    """A job that is an Optuna trial (`trial` set by the sweeper) reports per epoch and may be pruned."""
    if not cfg.get("trial"):
        return []
    from bayesdrive.search.pruning import OptunaPruning

    return [OptunaPruning(**cfg.trial, monitor=cfg.optimized_metric)]


def failure_status(err: BaseException) -> str:
    return next((status for cls, status in FAILURE_STATUSES if isinstance(err, cls)), "failed")


def train(cfg: DictConfig) -> dict[str, Any]:
    """Run the job described by `cfg`; returns the record written to `metrics.json`.

    A job that raises still leaves a record (status from `failure_status`, the error in one line), so a
    sweep's report can say why it is missing; the exception is then re-raised for the caller to handle.
    A job told to stop leaves an `interrupted` record (bayesdrive.stopping). With `ckpt_path=last` a job
    whose folder already holds its completed record returns it: a resumed sweep skips the finished jobs.
    """
    output_dir = Path(cfg.paths.output_dir)
    started = time.time()
    try:
        validate(cfg)
        if (done := completed_record(cfg, output_dir)) is not None:
            log.info("%s: completed before, not run again (ckpt_path=last)", output_dir / "metrics.json")
            return done
        fields = {"method": method_name(cfg), "dropout": OmegaConf.select(cfg, "dropout.kind")}
        with stopping.recording(cfg, output_dir / "metrics.json", "train.py", **fields):
            return _train(cfg, output_dir, started)
    except Exception as err:
        cause = input_error(err)  # a constructor's ConfigError, not Hydra's wrapping of it
        if is_rank_zero():  # a DDP child rank's failure must not replace rank 0's record
            atomic_write_json(output_dir / "metrics.json", _failure_record(cfg, cause or err, started))
        if cause is not None and cause is not err:
            raise cause from None
        raise


def completed_record(cfg: DictConfig, output_dir: Path) -> dict[str, Any] | None:
    """The folder's record when `ckpt_path=last` and it is this config's completed one, else None."""
    path = output_dir / "metrics.json"
    if cfg.ckpt_path != "last" or not path.exists():
        return None
    record = read_record(path)
    same = record.get("status") == "completed" and record.get("config_hash") == config_hash(cfg)
    return record if same else None


def method_name(cfg: DictConfig) -> str | None:
    """The uncertainty method's `name` read off its class, nothing built: a job that failed before (or
    while) its method was built still says which it was. None where `method._target_` names no class."""
    if cfg.get("method") is None:
        return MCDropout.name  # the module's default
    module, _, attr = str(OmegaConf.select(cfg, "method._target_")).rpartition(".")
    try:
        cls = getattr(importlib.import_module(module), attr, None)
    except (ImportError, ValueError):  # ValueError: a target without a module
        return None
    return cls.name if isinstance(cls, type) and issubclass(cls, Method) else None


def _failure_record(cfg: DictConfig, err: BaseException, started: float) -> dict[str, Any]:
    message = " ".join(f"{type(err).__name__}: {err}".split())[:1000]
    return job_record(
        cfg,
        failure_status(err),
        method=method_name(cfg),
        dropout=OmegaConf.select(cfg, "dropout.kind"),
        error=message,
        runtime_s=round(time.time() - started, 2),
    )


def _train(cfg: DictConfig, output_dir: Path, started: float) -> dict[str, Any]:
    pl.seed_everything(cfg.seed, workers=True)

    datamodule = build_datamodule(cfg.data)
    model: SteeringModule = hydra.utils.instantiate(cfg.model)
    model.set_label_statistics(*datamodule.train_label_stats())  # loads the frames
    _check_conformal_window(cfg, datamodule)
    novelty_settings: NoveltyConfig = OmegaConf.to_object(cfg.novelty)  # type: ignore[assignment]
    if novelty_settings.enabled:
        check_layers(model.net, novelty_settings.layers)
    model.run_config = OmegaConf.to_container(cfg, resolve=True)  # type: ignore[assignment]
    loggers = _instantiate_all(cfg.get("logger"))
    callbacks = _instantiate_all(cfg.get("callbacks")) + _trial_callbacks(cfg) + [stopping.SafePoints()]
    if not loggers:  # an LR monitor has nothing to write to without a logger (Lightning refuses it)
        callbacks = [cb for cb in callbacks if not isinstance(cb, LearningRateMonitor)]
    precision = trainer_precision(str(cfg.trainer.precision), str(cfg.trainer.accelerator))
    trainer: pl.Trainer = hydra.utils.instantiate(
        cfg.trainer, callbacks=callbacks, logger=loggers or False, precision=precision
    )

    try:
        return _run_stages(cfg, output_dir, started, datamodule, model, trainer, novelty_settings)
    except stopping.Stopped as stop:
        stop.where |= {
            "epoch": trainer.current_epoch,
            "step": trainer.global_step,
            "checkpoint": _last_checkpoint(trainer),
        }
        raise


def _last_checkpoint(trainer: pl.Trainer) -> str | None:
    """The newest whole-epoch checkpoint: a stopped job resumes from it (the stopped epoch runs again).
    Validate and test restore the callbacks' state from the best checkpoint, whose `last_model_path` is
    empty when the best epoch was the first, so the file is looked for where the callback writes it."""
    for cb in trainer.checkpoint_callbacks:
        if not isinstance(cb, ModelCheckpoint):
            continue
        paths = [Path(cb.last_model_path)] if cb.last_model_path else []
        if cb.dirpath:
            paths.append(Path(cb.dirpath) / f"{cb.CHECKPOINT_NAME_LAST}{cb.FILE_EXTENSION}")
        for path in paths:
            if path.exists():
                return str(path.resolve())
    return None


def _run_stages(
    cfg: DictConfig,
    output_dir: Path,
    started: float,
    datamodule: Any,
    model: SteeringModule,
    trainer: pl.Trainer,
    novelty_settings: NoveltyConfig,
) -> dict[str, Any]:
    status = "completed"
    ckpt = cfg.ckpt_path
    timing: dict[str, float] = {}
    if cfg.train:
        with _timed(timing, "fit_s"), stopping.phase("fit"):
            trainer.fit(model, datamodule=datamodule, ckpt_path=ckpt)
        status = "diverged" if model.diverged else status
        ckpt = _best_checkpoint(trainer)
    if status == "completed":
        with stopping.phase("validate"):
            trainer.validate(model, datamodule=datamodule, ckpt_path=ckpt, verbose=False)
        if cfg.test:
            with _timed(timing, "test_s"), stopping.phase("test"):
                trainer.test(model, datamodule=datamodule, ckpt_path=ckpt or None, verbose=False)

    results = model.results
    frames = getattr(datamodule, "frames", None)
    calibration = (
        calibration_frames(results["val"]["arrays"], frames) if "val" in results and frames else None
    )
    if ckpt and trainer.is_global_zero and model.recalibrations:
        store_recalibration(ckpt, model.recalibration, calibration)
    conformal = _conformal_sections(cfg, results, frames, calibration, output_dir, trainer)
    novelty = _novelty_section(cfg, novelty_settings, model, datamodule, ckpt, trainer)
    reference = (results.get("val") or {}).get("baselines", {}).get("rmse_zero")
    record = job_record(
        cfg,
        status,
        method=model.method.name,
        dropout=cfg.dropout.kind,
        val=(results.get("val") or {}).get("metrics", {}),
        test=(results.get("test") or {}).get("metrics", {}),
        baselines={split: r["baselines"] for split, r in results.items()},
        convergence=convergence_summary(model.history["val_loss"], (reference or 0.0) ** 2)
        | {"epochs": len(model.history["val_loss"]), **model.history},
        curves={split: r["curves"] for split, r in results.items()},
        recalibration=_recalibration_section(model),
        **({"conformal": conformal} if conformal else {}),
        **({"novelty": novelty} if novelty else {}),
        timing=_timing_section(timing, model.results),
        runtime_s=round(time.time() - started, 2),
        checkpoint=ckpt,
    )
    if status == "diverged":
        record["error"] = f"non-finite training loss in epoch {model.diverged_epoch}; training stopped"
    if trainer.is_global_zero:
        record |= data_sections(datamodule, results, output_dir, trainer.loggers)
        _save_predictions(output_dir, results)
        atomic_write_json(output_dir / "metrics.json", record)
        print_summary(record)
        print(f"run folder: {output_dir.resolve()}")
    finish_runs(trainer, record)  # each job closes its own W&B run (a multirun's next job opens a new one)
    return record


@contextlib.contextmanager
def _timed(timing: dict[str, float], key: str) -> Iterator[None]:
    t0 = time.perf_counter()
    yield
    timing[key] = round(time.perf_counter() - t0, 2)


def _timing_section(timing: dict[str, float], results: dict[str, dict[str, Any]]) -> dict[str, float]:
    """Each method's cost: training seconds, and the test pass's frames/s at its own sample count."""
    n = (results.get("test") or {}).get("metrics", {}).get("n")
    if n and timing.get("test_s"):
        timing["test_frames_per_s"] = round(n / timing["test_s"], 1)
    return timing


def _check_conformal_window(cfg: DictConfig, datamodule: Any) -> None:
    """Before training: the test split must hold a whole `conformal.window_s` of one drive."""
    frames = getattr(datamodule, "frames", None)
    if cfg.conformal.kind == "none" or not cfg.test or frames is None:
        return
    test = frames.indices("test")
    check_window(float(cfg.conformal.window_s), frames.drive[test], frames.time_s[test], "split test")


def _conformal_sections(
    cfg: DictConfig,
    results: dict[str, dict[str, Any]],
    frames: Any,
    calibration: dict[str, Any] | None,
    output_dir: Path,
    trainer: pl.Trainer,
) -> dict[str, Any]:
    """`conformal` of metrics.json per split the validation frames calibrate (test); the per-frame
    half-widths and hits join the split's predictions, the figure the run folder, the numbers the loggers."""
    settings: ConformalConfig = OmegaConf.to_object(cfg.conformal)  # type: ignore[assignment]
    if settings.kind == "none" or calibration is None:
        return {}
    sections = {}
    for split, result in results.items():
        if split == "val":
            continue
        frame_arrays = calibration_frames(result["arrays"], frames)
        arrays, sections[split] = conformal_split(settings, frame_arrays, calibration)
        result["arrays"] |= arrays
        if trainer.is_global_zero:
            fig = conformal_figure(frame_arrays, arrays, sections[split], settings.levels)
            fig.savefig(output_dir / f"conformal_{split}.png", dpi=120)
    flat = {
        f"conformal/{split}/{k}": float(v)
        for split, section in sections.items()
        for k, v in section.items()
        if isinstance(v, int | float) and not isinstance(v, bool)
    }
    for lg in trainer.loggers if trainer.is_global_zero else ():
        lg.log_metrics(flat)
        lg.save()
    return sections


def _novelty_section(
    cfg: DictConfig,
    settings: NoveltyConfig,
    model: SteeringModule,
    datamodule: Any,
    ckpt: str | None,
    trainer: pl.Trainer,
) -> dict[str, Any]:
    """Fit the novelty scorer on the training frames' features (the tested weights), store it with the
    checkpoint, add each frame's scores and p-values to its split's predictions, and say per split how
    often handing over at p <= delta raises a false alarm on familiar frames and catches a bad one."""
    results = model.results
    if not settings.enabled or "val" not in results:
        return {}
    features = {
        split: loader_features(model.net, datamodule.eval_dataloader(split), settings.layers)
        for split in ("train", *results)
    }
    scorer, fit = fit_novelty(settings, features["train"][0], features["val"][0], int(cfg.seed))
    model.novelty = scorer
    if ckpt and trainer.is_global_zero:
        store_novelty(ckpt, scorer)
    log.info(
        "novelty: %s on %s fitted on %d training frames in %.1f s (%.2f MB)",
        ", ".join(settings.scores), ", ".join(settings.layers), fit["train_frames"], fit["fit_s"],
        fit["bytes"] / 1e6,
    )  # fmt: skip
    val = results["val"]["arrays"]
    bad_error = float(np.quantile(np.abs(val["target"] - val["mean"]), 0.95))
    heldout = getattr(datamodule, "heldout", None)
    section: dict[str, Any] = {"fit": fit, "layers": list(settings.layers), "bad_error": bad_error}
    for split, result in results.items():
        arrays = result["arrays"]
        feats, index = features[split]
        rows = rows_of(index, arrays["index"])
        arrays |= scorer.columns({k: v[rows] for k, v in feats.items()})
        arrays |= variance_columns(val["var"], arrays["var"])
        familiar = np.ones(len(rows), bool) if heldout is None else ~heldout[arrays["index"]]
        section[split] = alarm_summary(arrays, familiar, bad_error, settings.delta)
    return section


def rows_of(index: np.ndarray, wanted: np.ndarray) -> np.ndarray:
    """Positions in `index` of each frame index in `wanted` (the gathered predictions' order)."""
    order = np.argsort(index, kind="stable")
    return order[np.searchsorted(index[order], np.asarray(wanted, dtype=np.int64))]


def _recalibration_section(model: SteeringModule) -> dict[str, Any]:
    """The map in use and, fitted on the same validation split, every map's val/test metrics side by side."""
    by_kind = {
        k: {"params": r.params() | {"knots": None}}
        | {s: res["recalibrated"][k] for s, res in model.results.items()}
        for k, r in model.recalibrations.items()
    }
    return {"kind": model.recalibration.kind, "fitted_on": "val", "by_kind": by_kind}


def metric_value(record: dict[str, Any], name: str | Sequence[str]) -> float | list[float | None] | None:
    """`val/rmse` -> record['val']['rmse']; None for a missing or null metric; a list of names -> a list."""
    if not isinstance(name, str):
        return [metric_value(record, n) for n in name]  # type: ignore[misc]
    section, _, key = name.partition("/")
    value = record.get(section, {}).get(key)
    return None if value is None else float(value)

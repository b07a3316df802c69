"""Evaluate trained checkpoints over a grid of T and kappa without retraining.

One MC draw of T_max samples per checkpoint gives the metrics for every T <= T_max as prefixes of the
same samples. Samples are drawn in blocks of `mc.block` passes, each block seeded from (seed, split,
batch, block), so the first t samples of any draw are the same whatever T_max was asked for: a draw can
be cached (keyed by checkpoint content, data, split, seed and sampler settings) and later extended.
"""

from __future__ import annotations

import csv
import hashlib
import math
import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import hydra
import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf, open_dict

from bayesdrive.checkpoints import load_module
from bayesdrive.config import ConfigError, SamplerConfig, validate_evaluate
from bayesdrive.control.humans import SimulatedHuman, build_human
from bayesdrive.control.recorded import kappa_rows, rmse, track_drives
from bayesdrive.data.cache import growing_array
from bayesdrive.data.logsource import LogSource, decode
from bayesdrive.data.preprocess import BadFrame
from bayesdrive.figures import metric_curve
from bayesdrive.metrics import split_metrics
from bayesdrive.metrics.conditions import ood_summary
from bayesdrive.metrics.recalibration import Recalibration
from bayesdrive.metrics.registry import T_CURVE
from bayesdrive.models import SteeringModule
from bayesdrive.predictor import Predictor, moments
from bayesdrive.records import atomic_write_json, read_record
from bayesdrive.seeding import derived_seed

SAMPLES_VERSION = 1


@dataclass
class Draw:
    """MC samples of one split: frame index, target, drive and time per frame, samples (T, N) in 1/m."""

    index: np.ndarray
    target: np.ndarray
    drive: np.ndarray
    time_s: np.ndarray
    samples: np.ndarray


def t_grid(grid: Iterable[int], samples: int) -> list[int]:
    """The T values evaluated: grid entries up to `samples`, and `samples` itself."""
    return sorted({int(t) for t in grid if int(t) <= samples} | {samples})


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


# ---- sampling -----------------------------------------------------------------------------------
def file_digest(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()[:16]


def checkpoint_data(module: SteeringModule, cfg: DictConfig) -> dict[str, Any]:
    """The training run's data config, with frames read from this machine's cache."""
    data = dict(module.run_config["data"])  # type: ignore[index]
    return data | {"cache_dir": str(cfg.paths.cache_dir)}


def other_logs_data(module: SteeringModule, cfg: DictConfig) -> dict[str, Any]:
    """`data=` of logs the checkpoint never saw: their reader and labels, the checkpoint's network input.

    The frame shape and colour space are always the checkpoint's; the crop rows too (the same camera),
    unless `preprocess=data` takes them from `data=` (another camera).
    """
    own = module.run_config["data"]  # type: ignore[index]
    cfg = cfg.copy()
    with open_dict(cfg):
        cfg.data.image_shape = list(own["image_shape"])
        cfg.data.color = own.get("color", "rgb")
        for key, off in (
            ("augment", None),
            ("rebalance", False),
            ("holdout", None),
            ("label_smoothing_s", 0.0),
        ):
            cfg.data[key] = off
    data = OmegaConf.to_container(cfg.data, resolve=True)
    assert isinstance(data, dict)
    crop = own.get("source", {}).get("preprocess")
    if crop and cfg.preprocess == "checkpoint" and "preprocess" in data.get("source", {}):
        data["source"]["preprocess"] = dict(crop)
    return data


def check_frames_feed(datamodule: Any, ckpt: Path, data: dict[str, Any]) -> None:
    """One line naming both shapes when the logs' first frame cannot become the checkpoint's input."""
    source = datamodule.source
    if not isinstance(source, LogSource):
        return
    table = source.reader.read()
    if not table.refs:
        return  # the source's own error says the log is empty
    image = decode(table.refs[0])
    try:
        source.preprocess(image)
    except BadFrame as err:
        p = source.preprocess
        raise ConfigError(
            f"data.root={data.get('root')}: its frames ({'x'.join(map(str, image.shape))} HxWxC) cannot "
            f"feed checkpoint {ckpt} (frames cropped by top {p.crop_top} + bottom {p.crop_bottom} rows "
            f"to {p.height}x{p.width}x3, {data.get('color', 'rgb')}): {err}"
        ) from err


def draw_blocks(
    predictor: Predictor, loader: Iterable, blocks: range, block: int, seed: int, split: str
) -> np.ndarray:
    """Samples (len(blocks) * block, N) in 1/m; block b of batch i always comes from the same seed."""
    per_batch = []
    for i, (x, _, _) in enumerate(loader):
        parts = []
        for b in blocks:
            torch.manual_seed(derived_seed(seed, "evaluate", split, i, b))
            parts.append(predictor.samples(x, block).double().numpy())
        per_batch.append(np.concatenate(parts, axis=0))
    return np.concatenate(per_batch, axis=1)


def split_frames(datamodule: Any, split: str) -> tuple[Any, dict[str, np.ndarray]]:
    index = np.asarray(datamodule.dataset(split).indices)
    if not len(index):
        raise ConfigError(f"split {split!r} has no frames in this data source (split=all takes every frame)")
    frames = datamodule.frames
    return datamodule.eval_dataloader(split), {
        "index": index,
        "target": np.asarray(frames.labels[index], dtype=np.float64),
        "drive": np.asarray(frames.drive[index]),
        "time_s": np.asarray(frames.time_s[index], dtype=np.float64),
    }


def cached_draw(predictor: Predictor, ckpt: Path, cfg: DictConfig, data: dict[str, Any], split: str) -> Draw:
    """At least `mc.samples` samples of the checkpoint on `split` of `data`, from the cache if it has them."""
    datamodule = hydra.utils.instantiate(OmegaConf.create(data))
    loader, frames = split_frames(datamodule, split)
    # a deterministic net needs one pass
    block, wanted = (int(cfg.mc.block), int(cfg.mc.samples)) if predictor.stochastic else (1, 1)
    n_blocks = math.ceil(wanted / block)
    spec = {
        "version": SAMPLES_VERSION,
        "checkpoint": file_digest(ckpt),
        "data": {k: v for k, v in data.items() if k != "cache_dir"},
        "split": split,
        "seed": int(cfg.seed),
        "block": block,
        "chunk": int(cfg.mc.chunk),
        "precision": str(cfg.mc.precision),
        "channels_last": bool(cfg.mc.channels_last),
    }

    def complete(cached: np.ndarray | None) -> np.ndarray:
        """The cached draw, extended by the blocks it lacks (parallel jobs on one checkpoint wait)."""
        have = 0 if cached is None else cached.shape[0] // block
        if cached is not None and have >= n_blocks:
            return cached
        extra = draw_blocks(predictor, loader, range(have, n_blocks), block, cfg.seed, split)
        return extra if cached is None else np.concatenate([cached[: have * block], extra], axis=0)

    if not cfg.mc.cache:
        return Draw(samples=complete(None), **frames)
    samples = growing_array(Path(cfg.paths.cache_dir) / "mc-samples", spec, complete)
    return Draw(samples=samples, **frames)


# ---- metrics over T and kappa -------------------------------------------------------------------
def prefix_metrics(draw: Draw, grid: Sequence[int], recal: Recalibration) -> dict[str, list[float | None]]:
    """Metric name -> values over `grid`, from the first t samples (population variance, recalibrated)."""
    columns: dict[str, list[float | None]] = {}
    for t in grid:
        mean, var = moments(draw.samples[: min(t, len(draw.samples))])
        metrics = split_metrics(draw.target, mean, recal.variance(var))
        for key, value in metrics.items():
            columns.setdefault(key, []).append(value)
    return columns


def human_commands(draw: Draw, human: SimulatedHuman, seed: int) -> np.ndarray:
    """The human's command per frame, drive by drive in time order (each drive its own seed)."""
    order = np.lexsort((draw.time_s, draw.drive))
    drives = [order[draw.drive[order] == d] for d in np.unique(draw.drive)]
    return track_drives(
        human,
        draw.target,
        drives,
        draw.time_s,
        lambda _, rows: derived_seed(seed, "human", str(draw.drive[rows[0]])),
    )


def kappa_curve(
    draw: Draw, kappas: Sequence[float], u_human: np.ndarray, predictor: Predictor
) -> dict[str, Any]:
    """Blended-command RMSE and mean human share per (unitless) kappa, with the network-only and
    human-only RMSE; `var_unit` is the checkpoint's label_scale^2 (control/recorded.py)."""
    mean, raw = moments(draw.samples)
    var_unit = float(predictor.label_scale) ** 2
    var = predictor.recalibration.variance(raw)
    rows = kappa_rows(draw.target, mean, var, u_human, kappas, var_unit=var_unit)
    return {
        "kappa": [float(k) for k in kappas],
        "var_unit": var_unit,
        "rmse": [r["rmse"] for r in rows],
        "human_share": [r["mean_share"] for r in rows],
        "rmse_network": rmse(mean, draw.target),
        "rmse_human": rmse(u_human, draw.target),
    }


def evaluate_checkpoint(ckpt: Path, cfg: DictConfig) -> dict[str, Any]:
    module = load_module(ckpt)
    mc: SamplerConfig = OmegaConf.to_object(cfg.mc)  # type: ignore[assignment]
    predictor = Predictor(module.net, module.label_scale, module.recalibration, mc)
    own = checkpoint_data(module, cfg)
    data = own if cfg.get("data") is None else other_logs_data(module, cfg)
    if data is not own:
        check_frames_feed(hydra.utils.instantiate(OmegaConf.create(data)), ckpt, data)
    draw = cached_draw(predictor, ckpt, cfg, data, str(cfg.split))
    grid = t_grid(cfg.mc.t_grid, int(cfg.mc.samples))
    run = module.run_config or {}
    job = job_dir_of(ckpt)
    u_human = human_commands(draw, build_human(cfg.human), int(cfg.seed))

    def own_test() -> Draw:
        return cached_draw(predictor, ckpt, cfg, own, "test")

    return {
        "checkpoint": str(ckpt.resolve()),
        "job_dir": str(job) if job else None,
        "dropout": run.get("dropout", {}).get("kind"),
        "run_seed": run.get("seed"),
        "data": None if data is own else {"source": data["source"].get("name"), "root": data.get("root")},
        "samples_drawn": int(draw.samples.shape[0]),
        "tau_inv": predictor.recalibration.tau_inv,
        "rmse_zero": float(np.sqrt(np.mean(draw.target**2))),
        "t": {"grid": grid, "metrics": prefix_metrics(draw, grid, predictor.recalibration)},
        "kappa": kappa_curve(draw, [float(k) for k in cfg.kappa], u_human, predictor),
        "ood": None if data is own else novelty(draw, own_test(), predictor),
    }


def novelty(other: Draw, own_test: Draw, predictor: Predictor) -> dict[str, Any]:
    """Does the network know it is somewhere new? The variance's AUROC for these frames vs its own test."""
    parts = [own_test, other]
    arrays = {
        "index": np.arange(sum(len(d.target) for d in parts)),
        "target": np.concatenate([d.target for d in parts]),
        "mean": np.concatenate([moments(d.samples)[0] for d in parts]),
        "var": np.concatenate([predictor.recalibration.variance(moments(d.samples)[1]) for d in parts]),
    }
    return ood_summary(arrays, np.repeat([False, True], [len(own_test.target), len(other.target)]))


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


# ---- outputs ------------------------------------------------------------------------------------
T_CURVE_METRICS = T_CURVE


def write_outputs(record: dict[str, Any], out: Path) -> None:
    """evaluation.json, t_curve.csv, kappa_curve.csv and the T and kappa figures in `out`."""
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_json(out / "evaluation.json", record)
    rows = record["checkpoints"]
    t_rows = [
        [r["checkpoint"], r["dropout"], r["run_seed"], t, *(r["t"]["metrics"][m][i] for m in T_CURVE_METRICS)]
        for r in rows
        for i, t in enumerate(r["t"]["grid"])
    ]
    _write_csv(out / "t_curve.csv", ["checkpoint", "dropout", "run_seed", "T", *T_CURVE_METRICS], t_rows)
    k_rows = [
        [r["checkpoint"], r["dropout"], r["run_seed"], k, r["kappa"]["rmse"][i], r["kappa"]["human_share"][i]]
        for r in rows
        for i, k in enumerate(r["kappa"]["kappa"])
    ]
    _write_csv(
        out / "kappa_curve.csv", ["checkpoint", "dropout", "run_seed", "kappa", "rmse", "human_share"], k_rows
    )
    by_kind: dict[str, list[dict[str, Any]]] = {}
    for r in rows:
        by_kind.setdefault(str(r["dropout"]), []).append(r)
    for metric in ("rmse", "nll", "calibration_error"):
        groups = _common_grid(by_kind, lambda r, m=metric: (r["t"]["grid"], r["t"]["metrics"][m]))
        if groups:
            grid = next(iter(groups.values()))[0]
            metric_curve(
                grid,
                {k: v for k, (_, v) in groups.items()},
                "T (MC samples)",
                f"{record['split']} {metric}",
                log_x=True,
            ).savefig(out / f"t_curve_{metric}.png", dpi=120)
    for key, label in (("rmse", "blended-command RMSE (1/m)"), ("human_share", "mean human share s")):
        groups = _common_grid(by_kind, lambda r, key=key: (r["kappa"]["kappa"], r["kappa"][key]))
        if groups:
            grid = np.asarray(next(iter(groups.values()))[0])
            x = np.where(grid > 0, grid, np.nan)  # kappa = 0 (network only) has no place on a log axis
            metric_curve(
                x,
                {k: v for k, (_, v) in groups.items()},
                "kappa (Var in units of label_scale$^2$)",
                label,
                log_x=True,
            ).savefig(out / f"kappa_curve_{key}.png", dpi=120)


def _common_grid(by_kind: dict[str, list[dict[str, Any]]], get: Any) -> dict[str, tuple[list, np.ndarray]]:
    """Per dropout kind: the shared x grid and the (runs, len(x)) values (NaN where undefined)."""
    out = {}
    for kind, rows in by_kind.items():
        pairs = [get(r) for r in rows]
        grid = pairs[0][0]
        if all(p[0] == grid for p in pairs):  # None (undefined at T = 1) becomes a gap in the curve
            out[kind] = (grid, np.asarray([[np.nan if v is None else v for v in p[1]] for p in pairs]))
    return out


def _write_csv(path: Path, header: list[str], rows: list[list[Any]]) -> None:
    with open(path, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(header)
        writer.writerows(rows)

"""One split's MC draw of a checkpoint: its data (own or other logs), seeded blocks, the growing cache.

A draw holds the network's raw outputs of every pass (label scale; a head's several values per frame), so
every method's predictive (`Predictor.of_outputs`) can be taken of any prefix of the passes. Passes are
drawn in blocks of `mc.block`, each block seeded from (seed, split, batch, block), so the first t passes
of any draw are the same whatever T_max was asked for: a draw is cached (keyed by checkpoint content,
data, split, seed and sampler settings) and later extended.
"""

from __future__ import annotations

import hashlib
import logging
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf, open_dict
from torch.utils.data import DataLoader

from bayesdrive import stopping
from bayesdrive.console import progress_log
from bayesdrive.data.cache import growing_array
from bayesdrive.data.datamodule import DrivingDataModule
from bayesdrive.data.logsource import LogSource, decode
from bayesdrive.data.preprocess import BadFrame
from bayesdrive.errors import ConfigError
from bayesdrive.mc.sampling import resolve_algorithm, resolve_precision
from bayesdrive.models import SteeringModule
from bayesdrive.models.predictor import Predictor
from bayesdrive.seeding import derived_seed

SAMPLES_VERSION = 2  # 2: raw outputs per pass (was: curvature samples)
log = logging.getLogger(__name__)


@dataclass
class Draw:
    """MC passes of one split: frame index, target, drive and time per frame; outputs (T, N[, values])."""

    index: np.ndarray
    target: np.ndarray
    drive: np.ndarray
    time_s: np.ndarray
    outputs: np.ndarray

    @property
    def passes(self) -> int:
        return int(self.outputs.shape[0])

    def predictive(self, predictor: Predictor, passes: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Mean and raw variance per frame in 1/m (float64) from the first `passes` passes (all: None)."""
        p = predictor.of_outputs(torch.from_numpy(self.outputs[:passes]))
        return p.mean.double().numpy(), p.var.double().numpy()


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


def check_frames_feed(datamodule: DrivingDataModule, ckpt: Path, data: dict[str, Any]) -> None:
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


def sampler_settings(predictor: Predictor, cfg: DictConfig) -> dict[str, Any]:
    """The sampler that runs, `auto` resolved (bf16 on one machine is fp32 on another): the draw cache's
    key, and each checkpoint's record, so evaluations compare across machines."""
    device = next(predictor.net.parameters()).device
    dtype = resolve_precision(str(cfg.mc.precision), device)
    return {
        "block": int(cfg.mc.block) if predictor.stochastic else 1,  # a deterministic net needs one pass
        "chunk": int(cfg.mc.chunk),
        "precision": {torch.bfloat16: "bf16", torch.float16: "fp16"}.get(dtype, "fp32"),  # type: ignore[arg-type]
        "channels_last": bool(cfg.mc.channels_last),
        # batched and factored passes round differently
        "algorithm": resolve_algorithm(str(cfg.mc.algorithm), predictor.net),
    }


def draw_blocks(
    predictor: Predictor, loader: DataLoader, blocks: range, block: int, seed: int, split: str
) -> np.ndarray:
    """Raw outputs (len(blocks) * block, N[, values]); block b of batch i always comes from one seed.

    Logs its progress (frames done, frames/s, time left) every 10 s or tenth: a long log's draw takes hours.
    """
    per_batch = []
    what = f"MC draw of {split}, passes {blocks.start * block}-{blocks.stop * block}"
    total = len(loader.dataset)  # type: ignore[arg-type]
    log.info("%s: %d frames, %d blocks of %d passes", what, total, len(blocks), block)
    batches = progress_log(loader, total, what, log, size=lambda batch: len(batch[0]))
    with stopping.phase(f"MC draw of {split}"):  # a stop waits for the block in hand (and its chunk)
        for i, (x, _, _) in enumerate(batches):
            parts = []
            for b in blocks:
                stopping.check()
                torch.manual_seed(derived_seed(seed, "evaluate", split, i, b))
                parts.append(predictor.outputs(x, block).double().numpy())
            per_batch.append(np.concatenate(parts, axis=0))
    return np.concatenate(per_batch, axis=1)


def split_frames(datamodule: DrivingDataModule, split: str) -> tuple[DataLoader, dict[str, np.ndarray]]:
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


def cached_draw(
    predictor: Predictor,
    ckpt: Path,
    cfg: DictConfig,
    data: dict[str, Any],
    split: str,
    datamodule: DrivingDataModule,
) -> Draw:
    """The first `mc.samples` passes of the checkpoint on `split` of `data` (its module: `datamodule`),
    from the cache if it has them."""
    loader, frames = split_frames(datamodule, split)
    sampler = sampler_settings(predictor, cfg)
    block, wanted = sampler["block"], (int(cfg.mc.samples) if predictor.stochastic else 1)
    n_blocks = math.ceil(wanted / block)
    spec = {
        "version": SAMPLES_VERSION,
        "checkpoint": file_digest(ckpt),
        "data": {k: v for k, v in data.items() if k != "cache_dir"},
        "split": split,
        "seed": int(cfg.seed),
        **sampler,
    }

    def complete(cached: np.ndarray | None) -> np.ndarray:
        """The cached draw, extended by the blocks it lacks (parallel jobs on one checkpoint wait)."""
        have = 0 if cached is None else cached.shape[0] // block
        if cached is not None and have >= n_blocks:
            return cached
        extra = draw_blocks(predictor, loader, range(have, n_blocks), block, cfg.seed, split)
        return extra if cached is None else np.concatenate([cached[: have * block], extra], axis=0)

    # the first `wanted` passes: a cache that holds more (a larger T asked before) gives the same numbers
    if not cfg.mc.cache:
        return Draw(outputs=complete(None)[:wanted], **frames)
    outputs = growing_array(Path(cfg.paths.cache_dir) / "mc-samples", spec, complete)
    return Draw(outputs=outputs[:wanted], **frames)

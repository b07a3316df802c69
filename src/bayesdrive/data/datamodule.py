"""LightningDataModule over any FrameSet source: uint8 frames in, normalised float tensors out."""

from __future__ import annotations

import json
import logging
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Protocol

import hydra
import lightning.pytorch as pl
import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf
from torch.utils.data import DataLoader, Dataset, Sampler

from bayesdrive.data.augment import Augment
from bayesdrive.data.frames import SPLITS, FrameSet
from bayesdrive.data.labels import (
    inverse_density_weights,
    label_histograms,
    plot_histograms,
    smoothed_training_labels,
)
from bayesdrive.data.preprocess import FrameBatch, frame_batch, to_color
from bayesdrive.errors import DataError
from bayesdrive.seeding import derived_seed

log = logging.getLogger(__name__)
# Keys of a data config that only its source reads, through interpolation (`${data.root}`), so that the
# command line says `data.root=...` rather than `data.source.reader.root=...`.
SOURCE_KEYS = ("root", "on_bad_frame")
FORMATS = ("local", "litdata")  # data.format: the memory-mapped cache, or LitData's streaming engine


class FrameSource(Protocol):
    def load(self, cache_dir: str) -> FrameSet: ...


class FrameDataset(Dataset):
    """Frames of one split as (image in [-1, 1], CHW float32; curvature label; global frame index).

    An item key is a position, or (position, epoch) from an augmenting sampler: the augmentation draw
    then depends only on (seed, epoch, frame index), never on which worker process loads the frame.
    A loader fetches a whole batch through `__getitems__`: one read of the frames and one colour and
    float conversion per batch, not per item.
    """

    def __init__(
        self,
        frames: FrameSet,
        indices: np.ndarray,
        augment: Augment | None = None,
        seed: int = 0,
        color: str = "rgb",
    ) -> None:
        self.frames = frames
        self.indices = indices
        self.augment, self.seed, self.color = augment, seed, color

    def __len__(self) -> int:
        return len(self.indices)

    def __getitem__(self, key: int | tuple[int, int]) -> tuple[torch.Tensor, torch.Tensor, int]:
        image, label, index = self.__getitems__([key])[0]
        return image, label, int(index)

    def __getitems__(self, keys: Sequence[int | tuple[int, int]]) -> list[tuple[torch.Tensor, ...]]:
        pairs = [key if isinstance(key, tuple) else (key, None) for key in keys]
        index = np.asarray(self.indices)[[i for i, _ in pairs]].astype(np.int64)
        return list(zip(*self.batch(index, [epoch for _, epoch in pairs]), strict=True))

    def batch(self, index: np.ndarray, epochs: Sequence[int | None]) -> FrameBatch:
        """Frames `index` (global) as a batch; each is augmented where its epoch is not None."""
        images = np.asarray(self.frames.images[index])
        labels = np.asarray(self.frames.labels[index], dtype=np.float32)
        return frame_batch(images, labels, index, epochs, self.augment, self.seed, self.color)


class EpochShuffleSampler(Sampler[int]):
    """A fresh permutation per epoch, derived from (seed, epoch): the order survives a resume.

    With `weights`, draws `size` positions with replacement (rebalancing); with `with_epoch`, yields
    (position, epoch) so the dataset can seed its augmentation from them.
    """

    def __init__(
        self, size: int, seed: int, weights: np.ndarray | None = None, with_epoch: bool = False
    ) -> None:
        self.size, self.seed, self.epoch = size, seed, 0
        self.weights = None if weights is None else torch.as_tensor(weights, dtype=torch.float64)
        self.with_epoch = with_epoch

    def set_epoch(self, epoch: int) -> None:
        self.epoch = epoch

    def __iter__(self) -> Iterator[int]:
        g = torch.Generator().manual_seed(derived_seed(self.seed, "order", self.epoch))
        if self.weights is None:
            order = torch.randperm(self.size, generator=g).tolist()
        else:
            order = torch.multinomial(self.weights, self.size, replacement=True, generator=g).tolist()
        return iter([(i, self.epoch) for i in order] if self.with_epoch else order)

    def __len__(self) -> int:
        return self.size


class DrivingDataModule(pl.LightningDataModule):
    """Splits, loaders and the data report of a source.

    `augment` (train only) and `rebalance` (inverse-density sampling over curvature bins) are off by
    default. `holdout` ({tag: [values]}) moves frames of those conditions out of train and val into
    test, for the out-of-distribution check. `label_smoothing_s` > 0 trains on the moving average of
    the labels over that many seconds (validation and test stay raw). `format="litdata"` streams the
    splits through LitData (bayesdrive.data.streaming; optimised under `stream_dir`, default
    `<cache_dir>/stream`). Build it from a data config with `build_datamodule`.
    """

    def __init__(
        self,
        source: FrameSource,
        cache_dir: str,
        image_shape: tuple[int, int, int] = (3, 66, 200),
        batch_size: int = 64,
        eval_batch_size: int = 100,
        num_workers: int = 0,
        seed: int = 0,
        color: str = "rgb",
        augment: Augment | None = None,
        rebalance: bool = False,
        holdout: Mapping[str, Sequence[str]] | None = None,
        label_smoothing_s: float = 0.0,
        format: str = "local",
        stream_dir: str | None = None,
    ) -> None:
        super().__init__()
        self.source, self.cache_dir = source, cache_dir
        self.image_shape = tuple(int(v) for v in image_shape)
        self.batch_size, self.eval_batch_size = batch_size, eval_batch_size
        self.num_workers, self.seed = num_workers, seed
        self.color, self.augment, self.rebalance = color, augment, rebalance
        self.holdout = {str(k): [str(v) for v in vs] for k, vs in (holdout or {}).items()}
        if label_smoothing_s < 0:
            raise DataError(f"data.label_smoothing_s must be >= 0, got {label_smoothing_s}")
        self.label_smoothing_s = float(label_smoothing_s)
        self.format, self.stream_dir = self._check_format(format, rebalance), stream_dir
        self.frames: FrameSet | None = None
        self.heldout: np.ndarray | None = None  # per frame: of a held-out condition
        to_color(np.zeros((1, 1, 3), np.uint8), color)  # rejects an unknown colour space now

    def setup(self, stage: str | None = None) -> None:
        frames = self.load_frames()
        for split in SPLITS:
            if not len(frames.indices(split)):
                raise DataError(
                    f"data split {split!r} is empty ({len(frames.labels)} frames, "
                    f"{len(np.unique(frames.drive))} drives): adjust the split ratios or block_s"
                )

    def load_frames(self) -> FrameSet:
        """The source's frames, checked against the network input (splits may be empty)."""
        if self.frames is not None:
            return self.frames
        frames = self.source.load(self.cache_dir)
        shape = frames.images.shape[1:]
        if (shape[2], shape[0], shape[1]) != self.image_shape:
            raise DataError(
                f"data.image_shape is {list(self.image_shape)} but the source gives "
                f"frames of {shape[0]}x{shape[1]}x{shape[2]} (HxWxC)"
            )
        self.heldout = self._hold_out(frames)
        if self.label_smoothing_s > 0:
            frames.labels = smoothed_training_labels(frames, self.label_smoothing_s)
        self.frames = frames
        return frames

    def _hold_out(self, frames: FrameSet) -> np.ndarray:
        mask = np.zeros(len(frames.labels), dtype=bool)
        for key, values in self.holdout.items():
            if key not in frames.tags:
                raise DataError(
                    f"data.holdout: {key!r} is not a condition tag of this source "
                    f"(tags: {', '.join(frames.tags) or 'none'})"
                )
            mask |= np.isin(frames.tags[key], values)
        if mask.any():
            frames.split = np.where(mask & np.isin(frames.split, ("train", "val")), "test", frames.split)
        return mask

    def dataset(self, split: str, train: bool = False) -> FrameDataset:
        """Frames of `split`; `all` is every frame (for logs the network was never trained on)."""
        if split == "all":
            frames = self.load_frames()
            indices = np.arange(len(frames.labels))
        else:
            self.setup()
            assert self.frames is not None
            frames, indices = self.frames, self.frames.indices(split)
        return FrameDataset(frames, indices, self.augment if train else None, self.seed, self.color)

    def train_label_stats(self) -> tuple[float, float]:
        """Mean and root mean square of the training labels."""
        self.setup()
        assert self.frames is not None
        labels = np.asarray(self.frames.labels[self.frames.indices("train")], dtype=np.float64)
        return float(labels.mean()), float(np.sqrt(np.mean(labels**2)))

    @staticmethod
    def _check_format(format: str, rebalance: bool) -> str:
        if format not in FORMATS:
            raise DataError(f"data.format must be one of {', '.join(FORMATS)}, got {format!r}")
        if format == "litdata" and rebalance:
            raise DataError("data.rebalance=true is not supported with data.format=litdata")
        return format

    def _stream_loader(self, split: str, train: bool, shard: bool = False) -> DataLoader:
        """LitData's loader over `split`, optimised on first use (train: shuffled per epoch, augmented).

        Train, and val/test inside the Trainer (`shard`), read this rank's shard; an eval loader otherwise
        reads the whole split in order on every rank, as the local format's does.
        """
        from litdata import StreamingDataLoader
        from litdata.utilities.env import _DistributedEnv

        from bayesdrive.data.streaming import FrameStream, stream_split

        ds = self.dataset(split, train)
        stream_dir = self.stream_dir or str(Path(self.cache_dir) / "stream")
        name = str(getattr(self.source, "name", type(self.source).__name__.lower().removesuffix("source")))
        folder = stream_split(ds.frames, split, ds.indices, stream_dir, name)
        # train: LitData's default drop_last (equal shards under DDP); eval: every frame, shards may differ
        drop_last = None if train else False
        stream = FrameStream(folder, ds, train, shuffle=train, seed=self.seed, drop_last=drop_last)
        if not (train or shard):
            stream.distributed_env = _DistributedEnv(world_size=1, global_rank=0, num_nodes=1)
        batch_size = self.batch_size if train else self.eval_batch_size
        return StreamingDataLoader(stream, batch_size=batch_size, num_workers=self.num_workers)

    def _loader(self, split: str, train: bool) -> DataLoader:
        if self.format == "litdata":
            return self._stream_loader(split, train)
        ds = self.dataset(split, train)
        sampler = None
        if train:
            weights = (
                inverse_density_weights(np.asarray(self.frames.labels)[ds.indices])
                if self.rebalance
                else None
            )
            sampler = EpochShuffleSampler(len(ds), self.seed, weights, with_epoch=self.augment is not None)
        return DataLoader(
            ds,
            batch_size=self.batch_size if train else self.eval_batch_size,
            sampler=sampler,
            num_workers=self.num_workers,
            persistent_workers=self.num_workers > 0,
        )

    def train_dataloader(self) -> DataLoader:
        return self._loader("train", train=True)

    def eval_dataloader(self, split: str) -> DataLoader:
        """Frames of `split` (train, val, test or all) in order, unaugmented."""
        return self._loader(split, train=False)

    def val_dataloader(self) -> DataLoader:
        if self.format == "litdata":
            return self._stream_loader("val", train=False, shard=True)
        return self.eval_dataloader("val")

    def test_dataloader(self) -> DataLoader:
        if self.format == "litdata":
            return self._stream_loader("test", train=False, shard=True)
        return self.eval_dataloader("test")

    def write_report(self, output_dir: str | Path) -> dict[str, object]:
        """`data/` of the run: label histograms (json + png), split and condition counts, skipped frames."""
        self.setup()
        assert self.frames is not None
        folder = Path(output_dir) / "data"
        folder.mkdir(parents=True, exist_ok=True)
        hist = label_histograms(self.frames)
        (folder / "label_histogram.json").write_text(json.dumps(hist))
        plot_histograms(hist, str(folder / "label_histogram.png"))
        split = self.frames.split
        summary = {
            "frames": {s: int((split == s).sum()) for s in [*SPLITS, "gap"]},
            "drives": {s: int(len(np.unique(self.frames.drive[split == s]))) for s in SPLITS},
            "conditions": {
                k: {
                    s: dict(
                        zip(
                            *map(np.ndarray.tolist, np.unique(v[split == s], return_counts=True)), strict=True
                        )
                    )
                    for s in SPLITS
                }
                for k, v in self.frames.tags.items()
            },
            "holdout": self.holdout,
            "skipped": len(self.frames.skipped),
        }
        (folder / "summary.json").write_text(json.dumps(summary, indent=1))
        if self.frames.skipped:
            (folder / "skipped.json").write_text(json.dumps(self.frames.skipped, indent=1))
        return summary


def build_datamodule(data: DictConfig | Mapping) -> DrivingDataModule:
    """The module a data config describes, its source-only keys (`SOURCE_KEYS`) resolved into the source."""
    node = OmegaConf.to_container(data, resolve=True) if isinstance(data, DictConfig) else dict(data)
    for key in SOURCE_KEYS:
        node.pop(key, None)  # type: ignore[union-attr]
    return hydra.utils.instantiate(OmegaConf.create(node))

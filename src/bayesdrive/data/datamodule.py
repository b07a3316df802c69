"""LightningDataModule over any FrameSet source: uint8 frames in, normalised float tensors out."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Protocol

import lightning.pytorch as pl
import numpy as np
import torch
from torch.utils.data import DataLoader, Dataset, Sampler

from bayesdrive.data.frames import FrameSet
from bayesdrive.seeding import derived_seed


class FrameSource(Protocol):
    def load(self, cache_dir: str) -> FrameSet: ...


class FrameDataset(Dataset):
    """Frames of one split as (image in [-1, 1], CHW float32; curvature label; global frame index)."""

    def __init__(self, frames: FrameSet, indices: np.ndarray) -> None:
        self.frames = frames
        self.indices = indices

    def __len__(self) -> int:
        return len(self.indices)

    def __getitem__(self, i: int) -> tuple[torch.Tensor, torch.Tensor, int]:
        j = int(self.indices[i])
        image = torch.from_numpy(np.array(self.frames.frames[j])).permute(2, 0, 1)
        image = image.float().div_(127.5).sub_(1.0)
        return image, torch.tensor(float(self.frames.labels[j])), j


class EpochShuffleSampler(Sampler[int]):
    """A fresh permutation per epoch, derived from (seed, epoch): the order survives a resume."""

    def __init__(self, size: int, seed: int) -> None:
        self.size, self.seed, self.epoch = size, seed, 0

    def set_epoch(self, epoch: int) -> None:
        self.epoch = epoch

    def __iter__(self) -> Iterator[int]:
        g = torch.Generator().manual_seed(derived_seed(self.seed, "order", self.epoch))
        return iter(torch.randperm(self.size, generator=g).tolist())

    def __len__(self) -> int:
        return self.size


class DrivingDataModule(pl.LightningDataModule):
    def __init__(
        self,
        source: FrameSource,
        cache_dir: str,
        image_shape: tuple[int, int, int] = (3, 66, 200),
        batch_size: int = 64,
        eval_batch_size: int = 100,
        num_workers: int = 0,
        seed: int = 0,
    ) -> None:
        super().__init__()
        self.source, self.cache_dir = source, cache_dir
        self.image_shape = tuple(int(v) for v in image_shape)
        self.batch_size, self.eval_batch_size = batch_size, eval_batch_size
        self.num_workers, self.seed = num_workers, seed
        self.frames: FrameSet | None = None

    def setup(self, stage: str | None = None) -> None:
        if self.frames is None:
            self.frames = self.source.load(self.cache_dir)
            shape = self.frames.frames.shape[1:]
            if (shape[2], shape[0], shape[1]) != self.image_shape:
                raise ValueError(f"data.image_shape is {list(self.image_shape)} but the source gives "
                                 f"frames of {shape[0]}x{shape[1]}x{shape[2]} (HxWxC)")
            for split in ("train", "val", "test"):
                if not len(self.frames.indices(split)):
                    raise ValueError(f"data split {split!r} is empty")

    def dataset(self, split: str) -> FrameDataset:
        self.setup()
        assert self.frames is not None
        return FrameDataset(self.frames, self.frames.indices(split))

    def train_label_stats(self) -> tuple[float, float]:
        """Mean and root mean square of the training labels."""
        self.setup()
        assert self.frames is not None
        labels = np.asarray(self.frames.labels[self.frames.indices("train")], dtype=np.float64)
        return float(labels.mean()), float(np.sqrt(np.mean(labels**2)))

    def _loader(self, split: str, train: bool) -> DataLoader:
        ds = self.dataset(split)
        return DataLoader(
            ds,
            batch_size=self.batch_size if train else self.eval_batch_size,
            sampler=EpochShuffleSampler(len(ds), self.seed) if train else None,
            num_workers=self.num_workers,
            persistent_workers=self.num_workers > 0,
        )

    def train_dataloader(self) -> DataLoader:
        return self._loader("train", train=True)

    def val_dataloader(self) -> DataLoader:
        return self._loader("val", train=False)

    def test_dataloader(self) -> DataLoader:
        return self._loader("test", train=False)

    def predict_dataloader(self) -> DataLoader:
        return self._loader("test", train=False)

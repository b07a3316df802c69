"""`data.format=litdata`: the splits as LitData optimised folders, read by LitData's streaming engine.

Beyond one machine a job streams its frames (sharded over DDP ranks and nodes, from a local folder or an
object store) instead of memory-mapping the local cache. `stream_split` writes one split once, in
global-index order, under the project's cache lock; `FrameStream` yields exactly `FrameDataset`'s items.

Order. With `shuffle=True` LitData (FullShuffle, a local disk) permutes the chunks of `CHUNK_FRAMES`
frames with `RandomState([seed, epoch])`, hands consecutive runs of them to the ranks and their loader
workers (a chunk may be split at a boundary), and permutes each worker's part of a chunk with
`RandomState([seed, n_chunks, epoch, chunk])`, `epoch` counting from 1. The order is the same for the
same seed, world size, worker count, batch size and epoch, and differs from the local format's (another
engine). On a parallel filesystem (NFS, Lustre, Vast) LitData assigns whole chunks in stripes instead
(WindowShuffle): again fixed by the seed, but another order.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import shutil
import tempfile
from collections.abc import Iterator
from functools import partial
from pathlib import Path
from typing import Any, Protocol

import numpy as np
from litdata import StreamingDataset, optimize

from bayesdrive.data.augment import Augment
from bayesdrive.data.cache import cache_key, locked
from bayesdrive.data.frames import FrameSet
from bayesdrive.data.preprocess import frame_batch

STREAM_VERSION = 1  # bump when the item layout changes
CHUNK_FRAMES = 256  # frames per chunk: ~10 MB of 66x200 RGB, the unit LitData shuffles and downloads
HASH_ROWS = 4096  # rows hashed at a time (bounded memory for large frame arrays)


def _digest(array: np.ndarray) -> str:
    h = hashlib.sha256(str((array.dtype, array.shape)).encode())
    for start in range(0, len(array), HASH_ROWS):
        h.update(np.ascontiguousarray(array[start : start + HASH_ROWS]).tobytes())
    return h.hexdigest()


def stream_key(frames: FrameSet) -> str:
    """Key of a FrameSet's streamed splits: its frames, split names and (possibly smoothed) labels.

    Memory-mapped frames are named by their cache entry (its folder is already a content key), others by
    a hash of their bytes.
    """
    origin = getattr(frames.images, "filename", None)
    images = f"{Path(origin).parent.name}:{list(frames.images.shape)}" if origin else _digest(frames.images)
    spec = {
        "format": STREAM_VERSION,
        "images": images,
        "split": _digest(np.asarray(frames.split).astype(str)),
        "labels": _digest(np.asarray(frames.labels)),
    }
    return cache_key(spec)


def _item(frames: FrameSet, index: int) -> dict[str, Any]:
    """One chunk item: the frame as stored (uint8 HWC), its label and its global index."""
    return {"image": np.asarray(frames.images[index]), "label": float(frames.labels[index]), "index": index}


@contextlib.contextmanager
def _work_dirs(folder: Path) -> Iterator[None]:
    """LitData's staging folders inside `folder` (not the shared default), so parallel writers never meet."""
    keys = ("DATA_OPTIMIZER_CACHE_FOLDER", "DATA_OPTIMIZER_DATA_CACHE_FOLDER")
    saved = {key: os.environ.get(key) for key in keys}
    os.environ.update({key: str(folder / key.lower()) for key in keys})
    try:
        yield
    finally:
        for key, value in saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value


def write_split(frames: FrameSet, indices: np.ndarray, target: Path) -> None:
    """`litdata.optimize` the frames `indices` into `target`, in that order (one worker, no reordering)."""
    tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.", dir=target.parent))
    try:
        with _work_dirs(tmp / "work"):
            optimize(
                fn=partial(_item, frames),
                inputs=[int(i) for i in indices],
                output_dir=str(tmp / "chunks"),
                chunk_size=CHUNK_FRAMES,
                num_workers=1,
                reorder_files=False,
                keep_data_ordered=True,
                start_method="fork",
                verbose=False,
            )
        if target.exists():  # a stale folder without its index (never renamed into place complete)
            shutil.rmtree(target)
        os.replace(tmp / "chunks", target)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def stream_split(frames: FrameSet, split: str, indices: np.ndarray, stream_dir: str, name: str) -> str:
    """The optimised folder of `split` (`<stream_dir>/<name>-<key>/<split>`), written on first use.

    Written into a temporary folder and renamed into place under the entry's lock: a folder with its
    `index.json` is a finished one, and concurrent ranks or jobs wait for the first writer.
    """
    entry = Path(stream_dir) / f"{name}-{stream_key(frames)}"
    target = entry / split
    if not (target / "index.json").exists():
        entry.mkdir(parents=True, exist_ok=True)
        with locked(entry, split):
            if not (target / "index.json").exists():
                write_split(frames, indices, target)
    return str(target)


class ItemSettings(Protocol):
    """What a stream takes from the local format's dataset (a `FrameDataset`) to build the same items."""

    augment: Augment | None
    seed: int
    color: str


class FrameStream(StreamingDataset):
    """A streamed split whose items equal `FrameDataset`'s: (image in [-1, 1] CHW float32, label, index).

    The conversion is `frame_batch` with the template's augmentation, seed and colour; with
    `augment_epochs` a frame's augmentation in LitData's epoch e (from 1) is the local format's of epoch
    e - 1, keyed by (seed, epoch, frame index) as there.
    """

    def __init__(
        self, input_dir: str, template: ItemSettings, augment_epochs: bool = False, **kwargs: Any
    ) -> None:
        super().__init__(input_dir, item_shuffle_window=0, **kwargs)
        self.augment, self.frame_seed, self.color = template.augment, template.seed, template.color
        self.augment_epochs = augment_epochs and template.augment is not None

    def __getitem__(self, index: Any) -> tuple[Any, Any, int]:
        item = super().__getitem__(index)
        epoch = self.current_epoch - 1 if self.augment_epochs else None
        batch = frame_batch(
            np.asarray(item["image"])[None],
            np.array([item["label"]], np.float32),
            np.array([item["index"]], np.int64),
            [epoch],
            self.augment,
            self.frame_seed,
            self.color,
        )
        return batch.images[0], batch.labels[0], int(batch.index[0])

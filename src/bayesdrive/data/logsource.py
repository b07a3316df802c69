"""The one path from a driving log to a FrameSet: read the index, decode + preprocess once into a
uint8 cache (worker processes, progress bar), convert labels with the vehicle, split without leakage.

The cache is keyed by the image refs (with their sizes and mtimes) and the preprocessing, not by the
split or the labels, so every run and sweep job over the same logs and crop reuses the same frames.
"""

from __future__ import annotations

import hashlib
import logging
import multiprocessing as mp
import os
from dataclasses import asdict, dataclass
from functools import partial
from typing import Any, Protocol

import numpy as np
from PIL import Image
from rich.progress import track

from bayesdrive.data.cache import cached_arrays
from bayesdrive.data.frames import FrameSet
from bayesdrive.data.preprocess import BadFrame, Preprocess
from bayesdrive.data.readers import H5_SEP, LogTable
from bayesdrive.data.splits import SplitSpec, assign_splits
from bayesdrive.data.vehicle import Vehicle
from bayesdrive.errors import DataError

log = logging.getLogger(__name__)
DECODER_VERSION = 1
BAD_FRAME_MODES = ("error", "skip")


class LogReader(Protocol):
    def read(self) -> LogTable: ...


_H5_FILES: dict[str, Any] = {}


def decode(ref: str) -> np.ndarray:
    """RGB uint8 (H, W, 3) of an image file or of `<file.h5>::<dataset>::<index>` (CHW in the file)."""
    if H5_SEP in ref:
        import h5py

        file, key, index = ref.split(H5_SEP)
        if file not in _H5_FILES:
            _H5_FILES[file] = h5py.File(file, "r")
        return np.ascontiguousarray(np.asarray(_H5_FILES[file][key][int(index)]).transpose(1, 2, 0))
    with Image.open(ref) as im:
        im.load()
        return np.asarray(im.convert("RGB"))


def _decode_one(ref: str, preprocess: Preprocess) -> tuple[np.ndarray | None, str]:
    try:
        return preprocess(decode(ref)), ""
    except FileNotFoundError:
        return None, f"image {ref} not found"
    except BadFrame as err:
        return None, f"image {ref}: {err}"
    except (OSError, ValueError, KeyError) as err:
        return None, f"image {ref} cannot be decoded ({type(err).__name__}: {err})"


def decode_all(refs: list[str], preprocess: Preprocess, workers: int) -> dict[str, np.ndarray]:
    """Frames (N, H, W, 3) uint8, an ok flag and a reason per ref; worker processes when workers > 1."""
    frames = np.zeros((len(refs), preprocess.height, preprocess.width, 3), dtype=np.uint8)
    reason = [""] * len(refs)
    work = partial(_decode_one, preprocess=preprocess)
    desc = f"decoding {len(refs)} frames"
    if workers > 1 and len(refs) > 1:
        ctx = mp.get_context("fork" if os.name == "posix" else None)
        with ctx.Pool(workers) as pool:
            results = pool.imap(work, refs, chunksize=32)
            for i, (img, why) in enumerate(track(results, total=len(refs), description=desc)):
                frames[i], reason[i] = (img if img is not None else 0), why
    else:
        for i, ref in enumerate(track(refs, description=desc)):
            img, reason[i] = work(ref)
            if img is not None:
                frames[i] = img
    return {"frames": frames, "ok": np.array([not r for r in reason]), "reason": np.array(reason, dtype=str)}


def refs_digest(refs: list[str]) -> str:
    """Identity of the decoded inputs: every ref with its file's size and mtime."""
    h = hashlib.sha256()
    stats: dict[str, str] = {}
    for ref in refs:
        file = ref.split(H5_SEP)[0]
        if file not in stats:
            try:
                st = os.stat(file)
                stats[file] = f"{st.st_size}:{st.st_mtime_ns}"
            except OSError:
                stats[file] = "missing"
        h.update(f"{ref}|{stats[file]}\n".encode())
    return h.hexdigest()[:24]


@dataclass
class LogSource:
    """Any log reader + vehicle + preprocessing + split; `on_bad_frame` is `error` or `skip`."""

    reader: LogReader
    vehicle: Vehicle
    preprocess: Preprocess
    split: SplitSpec
    on_bad_frame: str = "error"
    workers: int = 0  # decoding processes; 0 = min(8, cpu count)
    name: str = "logs"

    def __post_init__(self) -> None:
        if self.on_bad_frame not in BAD_FRAME_MODES:
            raise DataError(f"data.on_bad_frame must be error or skip, got {self.on_bad_frame!r}")

    def load(self, cache_dir: str) -> FrameSet:
        table = self.reader.read()
        skipped = self._check(table.bad, len(table.refs) + len(table.bad))
        if not table.refs:
            raise DataError(f"{self.name}: no usable frames in the log")
        spec = {
            "decoder": DECODER_VERSION,
            "refs": refs_digest(table.refs),
            "n": len(table.refs),
            "preprocess": asdict(self.preprocess),
        }
        workers = self.workers or min(8, os.cpu_count() or 1)
        arrays = cached_arrays(
            cache_dir, self.name, spec, lambda: decode_all(table.refs, self.preprocess, workers)
        )
        ok = np.asarray(arrays["ok"])
        reasons = np.asarray(arrays["reason"])
        bad = [(table.origin[i], str(reasons[i])) for i in np.flatnonzero(~ok)]
        skipped += self._check(bad, len(table.refs) + len(table.bad))
        keep = np.flatnonzero(ok)
        labels = self.vehicle.to_curvature(table.label[keep], table.kind).astype(np.float32)
        drive, time_s = table.drive[keep], table.time_s[keep]
        return FrameSet(
            images=arrays["frames"] if keep.size == len(ok) else np.asarray(arrays["frames"][keep]),
            labels=labels,
            split=assign_splits(drive, time_s, self.split),
            drive=drive,
            time_s=time_s,
            tags={k: v[keep] for k, v in table.tags.items()},
            skipped=skipped,
        )

    def _check(self, bad: list[tuple[str, str]], total: int) -> list[dict[str, str]]:
        """Raise on the first bad frame, or (skip mode) warn and return them."""
        if not bad:
            return []
        if self.on_bad_frame == "error":
            origin, reason = bad[0]
            more = f" (and {len(bad) - 1} more)" if len(bad) > 1 else ""
            raise DataError(f"{origin}: {reason}{more}; data.on_bad_frame=skip leaves such frames out")
        log.warning(
            "skipping %d bad frames of %d (%s: %s); the list is written to the run's data/skipped.json",
            len(bad),
            total,
            *bad[0],
        )
        return [{"origin": o, "reason": r} for o, r in bad]

"""The one path from a driving log to a FrameSet: read the index, decode + preprocess once into a
uint8 cache (worker processes, chunk by chunk straight to disk, resumable, a progress line in the log),
convert labels with the vehicle, split without leakage.

The cache is keyed by the image refs (with their sizes and mtimes) and the preprocessing, not by the
split or the labels, so every run and sweep job over the same logs and crop reuses the same frames. A
`corruption` (bayesdrive.data.corruptions) acts on each decoded image before preprocessing, as the camera
would see it, and enters the key only when set.
"""

from __future__ import annotations

import hashlib
import logging
import multiprocessing as mp
import os
from collections.abc import Callable, Iterator, Mapping
from dataclasses import asdict, dataclass
from functools import partial
from itertools import groupby
from pathlib import Path
from typing import Any, Protocol

import numpy as np
from PIL import Image

from bayesdrive.console import progress_log
from bayesdrive.data.cache import ChunkedArray, resumable_arrays
from bayesdrive.data.corruptions import CorruptionConfig, as_corruption, drive_clock
from bayesdrive.data.frames import FrameSet
from bayesdrive.data.preprocess import BadFrame, Preprocess
from bayesdrive.data.readers import H5_SEP, LogTable
from bayesdrive.data.splits import SplitSpec, assign_splits
from bayesdrive.data.vehicle import Vehicle
from bayesdrive.data.video import decode_frames, is_video_ref, split_video_ref
from bayesdrive.errors import DataError, check

log = logging.getLogger(__name__)
DECODER_VERSION = 1
Decoded = tuple[np.ndarray | None, str]  # a frame, or None and why it is unusable
CHUNK_FRAMES = 1024  # frames a worker decodes and writes at a time: its memory, the resume step
BAD_FRAME_MODES = ("error", "skip")


class LogReader(Protocol):
    def read(self) -> LogTable: ...


_H5_FILES: dict[str, Any] = {}


def decode(
    ref: str,
    preprocess: Preprocess | None = None,
    draft: bool = False,
    corruption: CorruptionConfig | None = None,
    clock_s: float = 0.0,
) -> np.ndarray:
    """RGB uint8 (H, W, 3) of an image file or of `<file.h5>::<dataset>::<index>` (CHW in the file),
    preprocessed when `preprocess` is given; `draft` lets a JPEG decode at a reduced size where
    `Preprocess.draft_scale` allows it (several times faster, within a pixel tolerance: docs/DATA.md).
    `corruption` acts on the whole decoded frame (`clock_s`: its time on its drive's clock) before
    preprocessing; a corrupted set decodes at full size, as the camera recorded it."""
    if H5_SEP in ref:
        import h5py

        file, key, index = ref.split(H5_SEP)
        if file not in _H5_FILES:
            _H5_FILES[file] = h5py.File(file, "r")
        image = np.ascontiguousarray(np.asarray(_H5_FILES[file][key][int(index)]).transpose(1, 2, 0))
        image = image if corruption is None else corruption.apply(image, ref, clock_s)
        return image if preprocess is None else preprocess(image)
    draft = draft and corruption is None
    with Image.open(ref) as im:
        scale = preprocess.draft_scale(im.size) if draft and preprocess and im.format == "JPEG" else 1
        if scale > 1:
            full = im.width
            im.draft("RGB", (im.width // scale, im.height // scale))
            scale = full // im.width  # what the decoder chose: at least the size asked for
        im.load()
        image = np.asarray(im.convert("RGB"))
    image = image if corruption is None else corruption.apply(image, ref, clock_s)
    if preprocess is None:
        return image
    return (preprocess.reduced(scale) if scale > 1 else preprocess)(image)


def _failure(ref: str, err: Exception) -> str:
    if isinstance(err, FileNotFoundError):
        return f"image {ref} not found"
    if isinstance(err, BadFrame):
        return f"image {ref}: {err}"
    return f"image {ref} cannot be decoded ({type(err).__name__}: {err})"


def decode_refs(
    refs: list[str],
    preprocess: Preprocess,
    draft: bool = False,
    corruption: CorruptionConfig | None = None,
    clock_s: np.ndarray | None = None,
) -> Iterator[Decoded]:
    """(frame or None, reason) per ref, in order; consecutive frames of one video decode in one pass.
    `corruption` acts on each frame at its `clock_s` (seconds on its drive's clock) before preprocessing."""
    clock = np.zeros(len(refs)) if clock_s is None else np.asarray(clock_s, dtype=np.float64)
    rows = groupby(enumerate(refs), key=lambda p: split_video_ref(p[1])[0] if is_video_ref(p[1]) else None)
    for file, run in rows:
        if file is None:
            for i, ref in run:
                try:
                    yield decode(ref, preprocess, draft, corruption, float(clock[i])), ""
                except (OSError, ValueError, KeyError) as err:  # BadFrame is a ValueError
                    yield None, _failure(ref, err)
        else:
            part = list(run)
            camera = _camera(corruption, [r for _, r in part], clock[[i for i, _ in part]])
            yield from _decode_video(file, [r for _, r in part], preprocess, camera)


def _camera(
    corruption: CorruptionConfig | None, refs: list[str], clock_s: np.ndarray
) -> Callable[[int, np.ndarray], np.ndarray]:
    """The frame at position k of `refs` as the camera shows it: corrupted, or as decoded."""
    if corruption is None:
        return lambda k, image: image
    return lambda k, image: corruption.apply(image, refs[k], float(clock_s[k]))


def _decode_video(
    file: str,
    refs: list[str],
    preprocess: Preprocess,
    camera: Callable[[int, np.ndarray], np.ndarray] = lambda k, image: image,
) -> Iterator[Decoded]:
    indices = [split_video_ref(r)[1] for r in refs]
    order = np.argsort(indices, kind="stable")
    out: list[Decoded] = [(None, "")] * len(refs)
    done = 0
    try:
        for done, frame in enumerate(decode_frames(file, [indices[i] for i in order]), start=1):
            try:
                out[order[done - 1]] = preprocess(camera(int(order[done - 1]), frame)), ""
            except BadFrame as err:
                out[order[done - 1]] = None, _failure(refs[order[done - 1]], err)
    except (OSError, ValueError) as err:
        for i in order[done:]:
            out[i] = None, _failure(refs[i], err)
    yield from out


def _decode_chunk(
    k: int,
    refs: list[str],
    clock_s: np.ndarray | None,
    frames: ChunkedArray,
    preprocess: Preprocess,
    draft: bool,
    corruption: CorruptionConfig | None = None,
) -> int:
    """Decode chunk `k` (its refs) into `frames`; runs in a worker process, writes only its own rows."""
    rows = frames.rows(k)
    out = np.zeros((len(rows), *frames.shape[1:]), dtype=np.uint8)
    bad = {}
    for pos, (image, reason) in enumerate(decode_refs(refs, preprocess, draft, corruption, clock_s)):
        if image is None:
            bad[str(rows.start + pos)] = reason
        else:
            out[pos] = image
    frames.write(k, out)
    frames.finish(k, {"bad": bad})
    return len(rows)


def decode_into(
    work: Path,
    refs: list[str],
    preprocess: Preprocess,
    workers: int,
    chunk_frames: int = CHUNK_FRAMES,
    draft: bool = False,
    corruption: CorruptionConfig | None = None,
    clock_s: np.ndarray | None = None,
) -> dict[str, np.ndarray]:
    """Frames of `refs` decoded chunk by chunk into `work/frames.npy` (memory: a chunk per process),
    skipping chunks a killed build finished; returns the ok flag and the reason per ref. `corruption`
    acts on each frame at `clock_s` (per ref: seconds since its drive's first frame)."""
    shape = (len(refs), preprocess.height, preprocess.width, 3)
    frames = ChunkedArray(work, "frames", shape, np.uint8, chunk_frames)
    todo = [k for k in range(frames.chunks) if k not in frames.done()]
    work_on = partial(_decode_chunk, frames=frames, preprocess=preprocess, draft=draft, corruption=corruption)

    def clock(r: range) -> np.ndarray | None:
        return None if clock_s is None else np.asarray(clock_s)[r.start : r.stop]

    jobs = ((k, refs[frames.rows(k).start : frames.rows(k).stop], clock(frames.rows(k))) for k in todo)
    left = sum(len(frames.rows(k)) for k in todo)
    if left < len(refs):
        log.info("resuming the frame cache build: %d of %d frames left", left, len(refs))
    if workers > 1 and len(todo) > 1:
        ctx = mp.get_context("fork" if os.name == "posix" else None)
        with ctx.Pool(min(workers, len(todo))) as pool:
            for _ in progress_log(pool.imap_unordered(_star(work_on), jobs), left, "decoding", log, size=int):
                pass
    else:
        for _ in progress_log((work_on(*job) for job in jobs), left, "decoding", log, size=int):
            pass
    reason = [""] * len(refs)
    for record in frames.done().values():
        for row, why in record["bad"].items():
            reason[int(row)] = why
    return {"ok": np.array([not r for r in reason]), "reason": np.array(reason, dtype=str)}


class _star:
    """f(*args) as a picklable callable of one tuple, for Pool.imap."""

    def __init__(self, f: Callable[..., Any]) -> None:
        self.f = f

    def __call__(self, args: tuple[Any, ...]) -> Any:
        return self.f(*args)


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
    chunk_frames: int = CHUNK_FRAMES
    draft: bool = False  # JPEG reduced-size decoding where the crop allows it (docs/DATA.md)
    # the frames as the camera would see them under an image corruption (bayesdrive.data.corruptions)
    corruption: CorruptionConfig | Mapping[str, Any] | None = None

    def __post_init__(self) -> None:
        if self.on_bad_frame not in BAD_FRAME_MODES:
            raise DataError(f"data.on_bad_frame must be error or skip, got {self.on_bad_frame!r}")
        check(self.chunk_frames >= 1, "data.source.chunk_frames", ">= 1", self.chunk_frames)
        self.corruption = as_corruption(self.corruption)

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
        if self.draft:
            spec["draft"] = True  # only when on: entries of full decoding keep their keys
        corruption = self.corruption
        assert corruption is None or isinstance(corruption, CorruptionConfig)
        if corruption is not None:
            spec["corruption"] = corruption.spec()  # only when set, as draft
            if corruption.splits is not None:
                spec["split"] = asdict(self.split)
        workers = self.workers or min(8, os.cpu_count() or 1)
        arrays = resumable_arrays(
            cache_dir,
            self.name,
            spec,
            partial(
                decode_into,
                refs=table.refs,
                preprocess=self.preprocess,
                workers=workers,
                chunk_frames=self.chunk_frames,
                draft=self.draft,
                corruption=corruption,
                clock_s=None if corruption is None else self._clock(table, corruption),
            ),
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

    def _clock(self, table: LogTable, corruption: CorruptionConfig) -> np.ndarray:
        """Each frame's time on its drive's clock; NaN outside the splits the corruption acts on."""
        split = None if corruption.splits is None else assign_splits(table.drive, table.time_s, self.split)
        return drive_clock(table.drive, table.time_s, split, corruption.splits)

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

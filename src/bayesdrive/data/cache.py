"""Array caches shared by every run and sweep job on the machine: the one locked cache of the project.

`cached_arrays`: a build-once entry, a folder of .npy files built in a work folder and renamed into place;
`resumable_arrays` hands the build that work folder, which survives a killed build, so a build that
records its progress there (`ChunkedArray`) goes on where it stopped. `growing_array`: one .npy that later
calls may extend (more MC samples of the same draw), written back atomically. All work under an exclusive
file lock per entry (`locked`), so concurrent builders wait instead of corrupting or duplicating work.
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import json
import os
import shutil
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from bayesdrive.records import atomic_write, atomic_write_json


def cache_key(spec: Mapping[str, Any]) -> str:
    blob = json.dumps(spec, sort_keys=True, default=str).encode()
    return hashlib.sha256(blob).hexdigest()[:16]


def cached_arrays(
    cache_dir: str | os.PathLike,
    name: str,
    spec: Mapping[str, Any],
    build: Callable[[], dict[str, np.ndarray]],
) -> dict[str, np.ndarray]:
    """Arrays for `spec`, built by `build()` on the first call and memory-mapped afterwards."""

    def from_scratch(work: Path) -> dict[str, np.ndarray]:
        for stale in work.iterdir():  # left by a killed build: nothing of it is reused
            shutil.rmtree(stale) if stale.is_dir() else stale.unlink()
        return build()

    return resumable_arrays(cache_dir, name, spec, from_scratch)


def resumable_arrays(
    cache_dir: str | os.PathLike,
    name: str,
    spec: Mapping[str, Any],
    build: Callable[[Path], Mapping[str, np.ndarray]],
) -> dict[str, np.ndarray]:
    """Arrays for `spec`: `build(work)` returns them or writes them as `work/<key>.npy` itself.

    `work` is the same folder (`.<entry>.partial`) for every build of the entry, kept when a build dies,
    so what the build finished there before is still there when it is called again.
    """
    root = Path(cache_dir)
    root.mkdir(parents=True, exist_ok=True)
    entry = root / f"{name}-{cache_key(spec)}"
    if not (entry / "spec.json").exists():
        with locked(root, entry.name):
            if not (entry / "spec.json").exists():
                work = root / f".{entry.name}.partial"
                work.mkdir(exist_ok=True)
                _finish_entry(entry, work, spec, build(work))
    return {p.stem: np.load(p, mmap_mode="r") for p in sorted(entry.glob("*.npy"))}


@contextlib.contextmanager
def locked(root: Path, name: str) -> Iterator[None]:
    """An exclusive lock on the entry `name` under `root` for the block."""
    with open(root / f".{name}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        yield


def growing_array(
    cache_dir: str | os.PathLike,
    spec: Mapping[str, Any],
    complete: Callable[[np.ndarray | None], np.ndarray],
) -> np.ndarray:
    """The array cached for `spec`, as `complete(cached or None)` returns it; written back when it grew.

    `complete` returns the cached array itself when it already suffices.
    """
    root = Path(cache_dir)
    root.mkdir(parents=True, exist_ok=True)
    entry = root / f"{cache_key(spec)}.npy"
    with locked(root, entry.stem):
        cached = np.load(entry) if entry.exists() else None
        array = complete(cached)
        if array is not cached:
            atomic_write(entry, lambda f: np.save(f, array))
    return array


def _finish_entry(entry: Path, work: Path, spec: Mapping[str, Any], arrays: Mapping[str, np.ndarray]) -> None:
    """Save `arrays` beside what the build wrote in `work`, drop its progress records, rename into place."""
    for key, value in arrays.items():
        np.save(work / f"{key}.npy", np.ascontiguousarray(value))
    for other in work.iterdir():
        if other.suffix != ".npy":
            shutil.rmtree(other) if other.is_dir() else other.unlink()
    (work / "spec.json").write_text(json.dumps(spec, sort_keys=True, default=str, indent=1))
    if entry.exists():  # a stale, incomplete entry from a build of the older layout
        shutil.rmtree(entry)
    os.replace(work, entry)


class ChunkedArray:
    """A .npy of `shape` in a build's work folder, filled one chunk of rows at a time by any process.

    The file is allocated whole (sparse) with np.save's header, so the finished file is byte for byte
    what `np.save` of the same array writes. A chunk counts as done once its rows are on disk and its
    record `<name>.chunks/<k>.json` exists; the record holds what the chunk's builder returned with it.
    """

    def __init__(self, work: Path, name: str, shape: tuple[int, ...], dtype: Any, chunk_rows: int) -> None:
        self.path, self.records = work / f"{name}.npy", work / f"{name}.chunks"
        self.shape, self.dtype, self.chunk_rows = tuple(shape), np.dtype(dtype), int(chunk_rows)
        layout = {"shape": list(self.shape), "dtype": self.dtype.str, "chunk_rows": self.chunk_rows}
        layout_file = work / f"{name}.layout.json"
        if not (
            self.path.exists() and layout_file.exists() and json.loads(layout_file.read_text()) == layout
        ):
            shutil.rmtree(self.records, ignore_errors=True)
            layout_file.unlink(missing_ok=True)
            np.lib.format.open_memmap(self.path, mode="w+", dtype=self.dtype, shape=self.shape).flush()
            layout_file.write_text(json.dumps(layout))
        self.records.mkdir(exist_ok=True)
        self.offset = int(np.load(self.path, mmap_mode="r").offset)
        self.row_bytes = int(np.prod(self.shape[1:], dtype=np.int64)) * self.dtype.itemsize

    @property
    def chunks(self) -> int:
        return -(-self.shape[0] // self.chunk_rows)

    def rows(self, k: int) -> range:
        return range(k * self.chunk_rows, min((k + 1) * self.chunk_rows, self.shape[0]))

    def done(self) -> dict[int, dict[str, Any]]:
        """Finished chunks and their records."""
        return {int(p.stem): json.loads(p.read_text()) for p in self.records.glob("*.json")}

    def write(self, k: int, rows: np.ndarray) -> None:
        """Chunk `k`'s rows, on disk when this returns (call `finish` to make it count)."""
        data = np.ascontiguousarray(rows, dtype=self.dtype)
        if data.shape != (len(self.rows(k)), *self.shape[1:]):
            raise ValueError(f"chunk {k} of {self.path} has shape {data.shape}")
        fd = os.open(self.path, os.O_WRONLY)
        try:
            view, at = memoryview(data).cast("B"), self.offset + self.rows(k).start * self.row_bytes
            while view:
                written = os.pwrite(fd, view, at)
                view, at = view[written:], at + written
            os.fsync(fd)
        finally:
            os.close(fd)

    def finish(self, k: int, record: dict[str, Any]) -> None:
        atomic_write_json(self.records / f"{k}.json", record)

"""Array caches shared by every run and sweep job on the machine: the one locked cache of the project.

`cached_arrays`: a build-once entry, a folder of .npy files built in a temporary folder and renamed into
place. `growing_array`: one .npy that later calls may extend (more MC samples of the same draw), written
back atomically. Both work under an exclusive file lock per entry (`locked`), so concurrent builders
wait instead of corrupting or duplicating work.
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import json
import os
import shutil
import tempfile
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from bayesdrive.records import atomic_write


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
    root = Path(cache_dir)
    root.mkdir(parents=True, exist_ok=True)
    entry = root / f"{name}-{cache_key(spec)}"
    if not (entry / "spec.json").exists():
        with locked(root, entry.name):
            if not (entry / "spec.json").exists():
                _write_entry(entry, spec, build())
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


def _write_entry(entry: Path, spec: Mapping[str, Any], arrays: dict[str, np.ndarray]) -> None:
    tmp = Path(tempfile.mkdtemp(prefix=f".{entry.name}.", dir=entry.parent))
    try:
        for key, value in arrays.items():
            np.save(tmp / f"{key}.npy", np.ascontiguousarray(value))
        (tmp / "spec.json").write_text(json.dumps(spec, sort_keys=True, default=str, indent=1))
        if entry.exists():  # a stale, incomplete entry from a killed build
            shutil.rmtree(entry)
        os.replace(tmp, entry)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise

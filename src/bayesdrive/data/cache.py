"""Build-once array caches shared by every run and sweep job on the machine.

A cache entry is a folder of .npy files, built in a temporary folder and renamed into place under
an exclusive file lock, so concurrent builders wait instead of corrupting or duplicating work.
"""

from __future__ import annotations

import fcntl
import hashlib
import json
import os
import shutil
import tempfile
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np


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
        with open(root / f".{entry.name}.lock", "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            if not (entry / "spec.json").exists():
                _write_entry(entry, spec, build())
    return {p.stem: np.load(p, mmap_mode="r") for p in sorted(entry.glob("*.npy"))}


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

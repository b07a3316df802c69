"""The job record `metrics.json`: one stable schema that sweeps, reports and searches read."""

from __future__ import annotations

import contextlib
import csv
import hashlib
import json
import math
import os
import tempfile
from collections.abc import Callable, Iterable, Iterator, Sequence
from pathlib import Path
from typing import IO, Any

from omegaconf import DictConfig, OmegaConf

import bayesdrive

UNHASHED_KEYS = ("seed", "paths", "trial", "ckpt_path")  # what may differ between seeds of one setting


def config_hash(cfg: DictConfig) -> str:
    """Hash of the config without seed and paths: all seeds of one setting share it.

    Interpolations are hashed as written (`${seed}`), so keys that follow the seed do not split a setting.
    """
    container = OmegaConf.to_container(cfg, resolve=False)
    assert isinstance(container, dict)
    for key in UNHASHED_KEYS:
        container.pop(key, None)
    blob = json.dumps(container, sort_keys=True, default=str).encode()
    return hashlib.sha256(blob).hexdigest()[:12]


def _clean(value: Any) -> Any:
    """JSON-safe: NaN and infinities become null."""
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_clean(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """A temp file beside `path` to write, renamed onto `path` when the block ends without error: readers
    never see half a file. The project's one atomic write (for writers that want a path, as ONNX does)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    os.close(fd)
    try:
        yield Path(tmp)
        os.chmod(tmp, 0o644)  # mkstemp's private mode would otherwise survive the rename
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def atomic_write(path: str | os.PathLike, write: Callable[[IO[bytes]], Any]) -> None:
    """`write` into a temp file beside `path`, then rename (`atomic_path`)."""
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        write(f)


def atomic_write_json(path: str | os.PathLike, payload: dict[str, Any]) -> None:
    text = json.dumps(_clean(payload), indent=2, allow_nan=False) + "\n"
    atomic_write(path, lambda f: f.write(text.encode()))


def write_csv(path: str | os.PathLike, header: Sequence[str], rows: Iterable[Sequence[Any]]) -> None:
    """A table as CSV, header first, written atomically: the one writer of evaluate's curves and the
    comparison's tables."""
    with atomic_path(path) as tmp, open(tmp, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(header)
        writer.writerows(rows)


# SLURM's variables of a running job -> the record's `slurm` keys.
SLURM_ENV = {
    "SLURM_JOB_ID": "job_id",
    "SLURM_ARRAY_JOB_ID": "array_job_id",
    "SLURM_ARRAY_TASK_ID": "array_task_id",
    "SLURM_RESTART_COUNT": "restart_count",
    "SLURM_JOB_PARTITION": "partition",
    "SLURM_JOB_NODELIST": "nodes",
}


def slurm_section() -> dict[str, Any]:
    """`{"slurm": {...}}` inside a SLURM job (its job id, array task, requeue count), else nothing."""
    if "SLURM_JOB_ID" not in os.environ:
        return {}
    found = {key: os.environ[var] for var, key in SLURM_ENV.items() if var in os.environ}
    found.setdefault("restart_count", "0")
    return {"slurm": {k: int(v) if v.isdigit() and k != "nodes" else v for k, v in found.items()}}


def job_record(cfg: DictConfig, status: str, **sections: Any) -> dict[str, Any]:
    return (
        {
            "status": status,
            "seed": int(cfg.seed) if "seed" in cfg else None,  # export has none
            "config_hash": config_hash(cfg),
            "version": bayesdrive.__version__,
        }
        | slurm_section()
        | sections
    )


def read_record(path: str | os.PathLike) -> dict[str, Any]:
    with open(path) as f:
        return json.load(f)

"""Read an offline W&B run back from its `.wandb` file: run info, config, history rows and summary.

The file is wandb's transaction log (LevelDB log framing of `wandb.proto` `Record` messages), the same
file `wandb sync` uploads. wandb >= 0.18 no longer ships a Python reader, so the framing is decoded here
and every record is parsed with wandb's own protobuf schema.
"""

from __future__ import annotations

import json
import os
import struct
import time
import zlib
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

BLOCK = 32768
HEADER = struct.Struct("<IHB")  # crc32, length, chunk type
FILE_HEADER = struct.Struct("<4sHB")  # ":W&B", magic, version
FULL, FIRST, MIDDLE, LAST = 1, 2, 3, 4


def raw_records(path: str | os.PathLike) -> Iterator[bytes]:
    """The payloads of a `.wandb` file, checksums verified; a tail still being written is left out."""
    data = Path(path).read_bytes()
    ident, _, _ = FILE_HEADER.unpack_from(data)
    if ident != b":W&B":
        raise ValueError(f"{path}: not a W&B run file")
    pos, pending = FILE_HEADER.size, b""
    while pos + HEADER.size <= len(data):
        left = BLOCK - pos % BLOCK
        if left < HEADER.size:  # block trailer too short for a header: zero padding
            pos += left
            continue
        crc, length, kind = HEADER.unpack_from(data, pos)
        chunk = data[pos + HEADER.size : pos + HEADER.size + length]
        pos += HEADER.size + length
        if kind == 0 and length == 0:
            continue
        if len(chunk) < length:
            return
        if zlib.crc32(chunk, zlib.crc32(bytes([kind]))) != crc:
            raise ValueError(f"{path}: corrupt record at byte {pos - length - HEADER.size}")
        if kind == FULL:
            yield chunk
        elif kind == FIRST:
            pending = chunk
        elif kind == MIDDLE:
            pending += chunk
        elif kind == LAST:
            yield pending + chunk
            pending = b""


def _set(target: dict[str, Any], item: Any) -> None:
    """One `{key | nested_key, value_json}` item into a nested dict (nested keys become nested dicts)."""
    keys = list(item.nested_key) or [item.key]
    for key in keys[:-1]:
        target = target.setdefault(key, {})
    target[keys[-1]] = json.loads(item.value_json)


@dataclass
class OfflineRun:
    """What an offline run recorded; `history` holds one dict per `log` call."""

    run_id: str = ""
    project: str = ""
    group: str = ""
    job_type: str = ""
    name: str = ""
    tags: list[str] = field(default_factory=list)
    config: dict[str, Any] = field(default_factory=dict)
    history: list[dict[str, Any]] = field(default_factory=list)
    summary: dict[str, Any] = field(default_factory=dict)
    files: list[str] = field(default_factory=list)
    artifacts: list[str] = field(default_factory=list)
    exit_code: int | None = None

    def logged_keys(self) -> set[str]:
        """Every key that any history row logged."""
        return {k for row in self.history for k in row}


def run_file(run_dir: str | os.PathLike) -> Path:
    files = sorted(Path(run_dir).glob("run-*.wandb"))
    if not files:
        raise FileNotFoundError(f"{run_dir}: no run-*.wandb file")
    return files[0]


def read_offline_run(run_dir: str | os.PathLike, wait_s: float = 30.0) -> OfflineRun:
    """Replay the run's records (a run folder `.../wandb/offline-run-*` or its `.wandb` file).

    `run.finish()` returns before wandb's writer process has flushed the file, so this waits up to
    `wait_s` for the run's exit record (everything before it is then complete); a run that never
    finished is returned as far as it was written.
    """
    path = Path(run_dir)
    path = path if path.is_file() else run_file(path)
    deadline = time.monotonic() + wait_s
    while True:
        run = _replay(path)
        if run.exit_code is not None or time.monotonic() >= deadline:
            return run
        time.sleep(0.1)


def _replay(path: Path) -> OfflineRun:
    from wandb.proto import wandb_internal_pb2 as pb

    out = OfflineRun()
    for raw in raw_records(path):
        record = pb.Record()
        record.ParseFromString(raw)
        kind = record.WhichOneof("record_type")
        if kind == "run":
            r = record.run
            out.run_id, out.project, out.group, out.job_type = r.run_id, r.project, r.run_group, r.job_type
            out.name, out.tags = r.display_name, list(r.tags)
            for item in r.config.update:
                _set(out.config, item)
        elif kind == "config":
            for item in record.config.update:
                _set(out.config, item)
        elif kind == "history":
            row: dict[str, Any] = {}
            for item in record.history.item:
                _set(row, item)
            out.history.append(row)
        elif kind == "summary":
            for item in record.summary.update:
                _set(out.summary, item)
        elif kind == "files":
            out.files += [f.path for f in record.files.files]
        elif kind == "artifact":
            out.artifacts.append(f"{record.artifact.type}:{record.artifact.name}")
        elif kind == "exit":
            out.exit_code = record.exit.exit_code
    return out


def offline_runs(root: str | os.PathLike) -> list[Path]:
    """Every offline run folder under `root` (a job folder or a whole sweep folder), in path order."""
    return sorted(p for p in Path(root).rglob("offline-run-*") if p.is_dir())

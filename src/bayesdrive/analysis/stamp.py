"""Reproducibility stamp of a report: code version, the compared configs, package versions, command."""

from __future__ import annotations

import platform
import subprocess
import sys
from datetime import datetime, timezone
from importlib import metadata
from pathlib import Path
from typing import Any

PACKAGES = ("bayesdrive", "torch", "lightning", "hydra-core", "omegaconf", "numpy", "scipy", "matplotlib")


def _git(*args: str, cwd: Path) -> str | None:
    try:
        out = subprocess.run(["git", *args], cwd=cwd, capture_output=True, text=True, timeout=10, check=True)
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip()


def _version(name: str) -> str | None:
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return None


def stamp(config_hashes: dict[str, list[str]], repo: Path | None = None) -> dict[str, Any]:
    """`config_hashes`: group -> the distinct config hashes of its jobs (one each if only seeds differ)."""
    repo = repo or Path(__file__).resolve().parents[3]
    status = _git("status", "--porcelain", "--untracked-files=no", cwd=repo)
    return {
        "created_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "command": " ".join([Path(sys.executable).name, "-m", "bayesdrive.analysis", *sys.argv[1:]]),
        "git_commit": _git("rev-parse", "HEAD", cwd=repo),
        "git_dirty": None if status is None else bool(status),
        "config_hashes": config_hashes,
        "python": platform.python_version(),
        "platform": platform.platform(),
        "packages": {p: _version(p) for p in PACKAGES},
    }

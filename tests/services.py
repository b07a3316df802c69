"""The local SLURM cluster and PostgreSQL server the service tests run against (scripts/*-local.sh).

A fixture starts its service through the script (idempotent: a running one is reused). Where the service
cannot start the test is skipped with the script's one-line reason, except in CI (`CI=true`), where a
service that does not start fails the test.
"""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SLURM_CONF = Path(os.environ.get("SLURM_LOCAL_DIR", "/tmp/bayesdrive-slurm")) / "slurm.conf"


def start(script: str) -> str:
    """Start `scripts/<script> start` and return its last line; skip (fail in CI) when it cannot start."""
    done = subprocess.run(
        ["bash", str(ROOT / "scripts" / script), "start"], capture_output=True, text=True, timeout=180
    )
    reason = (done.stderr.strip().splitlines() or [f"{script} exited {done.returncode}"])[-1]
    if done.returncode == 0:
        return done.stdout.strip().splitlines()[-1]
    if os.environ.get("CI") == "true":
        pytest.fail(f"service did not start: {reason}", pytrace=False)
    pytest.skip(f"service cannot start here: {reason}")


@pytest.fixture(scope="session")
def slurm_cluster() -> Path:
    """The slurm.conf of the running local cluster; SLURM_CONF is set for this process and its children."""
    start("slurm-local.sh")
    os.environ["SLURM_CONF"] = str(SLURM_CONF)
    return SLURM_CONF


@pytest.fixture(scope="session")
def postgres_url() -> str:
    """The storage URL of the running local PostgreSQL server's database."""
    line = start("postgres-local.sh")
    return line.split("storage ", 1)[1]

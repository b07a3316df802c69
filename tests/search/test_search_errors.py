"""A bad search space stops `train.py -m hparams_search=...` before any study or job exists."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.slow
def test_bad_search_space_string_gives_one_clear_error(tmp_path: Path) -> None:
    (tmp_path / "hparams_search").mkdir()
    (tmp_path / "hparams_search" / "typo.yaml").write_text(
        "# @package _global_\ndefaults:\n  - steering\nhydra:\n  sweeper:\n    params:\n"
        "      model.optimizer.lr: intervl(1e-4, 1e-1)\n"
    )
    result = subprocess.run(
        [
            sys.executable,
            str(ROOT / "train.py"),
            "-m",
            "hparams_search=typo",
            f"hydra.searchpath=[file://{tmp_path}]",
            "debug=fast",
            f"hydra.sweeper.storage=sqlite:///{tmp_path}/search.db",
            f"hydra.sweep.dir={tmp_path}/run",
        ],
        cwd=tmp_path,
        env={**os.environ, "OMP_NUM_THREADS": "1", "HYDRA_FULL_ERROR": "0"},
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode != 0
    assert "search space 'model.optimizer.lr=intervl(1e-4, 1e-1)'" in result.stderr
    assert "Unknown function 'intervl'" in result.stderr and "Traceback" not in result.stderr
    assert not (tmp_path / "search.db").exists() and not list(tmp_path.glob("run/*/metrics.json"))

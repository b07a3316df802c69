"""The apps' console: dependency tips and hints are dropped, everything else still shows; progress lines."""

from __future__ import annotations

import logging
import warnings
from typing import Any

import pytest
from rich.console import Console

from bayesdrive.apps.summary import print_summary
from bayesdrive.console import progress_log, quiet_dependencies
from conftest import hydra_compose


def test_dependency_hints_are_dropped_and_others_kept() -> None:
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        quiet_dependencies()
        warnings.warn(
            "The `srun` command is available on your system but is not used. HINT: ...",
            UserWarning,
            stacklevel=2,
        )
        warnings.warn("`isinstance(treespec, LeafSpec)` is deprecated", DeprecationWarning, stacklevel=2)
        warnings.warn("a warning about the run", UserWarning, stacklevel=2)
    assert [str(w.message) for w in seen] == ["a warning about the run"]


def test_lightning_tip_line_is_dropped(caplog: pytest.LogCaptureFixture) -> None:
    quiet_dependencies()
    log = logging.getLogger("lightning.pytorch.utilities.rank_zero")
    with caplog.at_level(logging.INFO, logger=log.name):
        log.info("💡 Tip: try our cloud")
        log.info("GPU available: False")
    assert [r.getMessage() for r in caplog.records] == ["GPU available: False"]


def test_the_joblib_launcher_composes_without_a_deprecation_notice() -> None:
    """Its loky workers compose the config before any filter of ours runs, so no notice may arise at all."""
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        cfg = hydra_compose("hydra/launcher=joblib")
    assert [str(w.message) for w in seen] == []
    assert cfg.hydra.launcher.n_jobs == -1 and cfg.hydra.launcher.prefer == "processes"  # one job per core


def test_the_summary_title_names_the_method_and_the_dropout() -> None:
    console = Console(record=True, width=120)
    record = {"status": "completed", "seed": 2, "method": "gaussian_head", "dropout": "spatial", "val": {}}
    print_summary(record, console)
    words = " ".join(console.export_text().split())  # a title wider than the table wraps
    assert words.startswith("bayesdrive: method=gaussian_head dropout=spatial seed=2 status=completed")


def _progress_lines(
    caplog: pytest.LogCaptureFixture, items: list, total: int, step_s: float, **kw: Any
) -> list[str]:
    """The lines of `progress_log` over `items` on a fake clock that moves `step_s` per item."""
    log = logging.getLogger("bayesdrive.test_progress")
    ticks = (step_s * k for k in range(10**6))
    caplog.clear()
    with caplog.at_level(logging.INFO, logger=log.name):
        assert list(progress_log(items, total, "draw", log, clock=lambda: next(ticks), **kw)) == items
    return [r.getMessage() for r in caplog.records]


def test_progress_lines_come_per_tenth_not_per_batch(caplog: pytest.LogCaptureFixture) -> None:
    """20 batches of 50 frames, 0.5 s each: a line every second batch, with rate and time left."""
    lines = _progress_lines(caplog, [[0] * 50] * 20, 1000, 0.5, size=len)
    assert len(lines) == 10
    assert lines[2] == "draw: 300/1000 frames, 100.0 frames/s, 0m 07s left"
    assert lines[-1] == "draw: 1000/1000 frames, 100.0 frames/s, took 0m 10s"


def test_progress_lines_come_every_ten_seconds_when_a_tenth_takes_longer(
    caplog: pytest.LogCaptureFixture,
) -> None:
    """One chunk per 3 s, 100 in all: lines after 12 s, 24 s, the first tenth (30 s), 42 s, ..."""
    lines = _progress_lines(caplog, [1] * 100, 100, 3.0, unit="chunks")
    assert [int(line.split()[1].split("/")[0]) for line in lines[:6]] == [4, 8, 10, 14, 18, 20]
    assert lines[0] == "draw: 4/100 chunks, 0.3 chunks/s, 4m 48s left"
    assert lines[-1] == "draw: 100/100 chunks, 0.3 chunks/s, took 5m 00s"


def test_progress_ends_on_the_count_reached(caplog: pytest.LogCaptureFixture) -> None:
    """Fewer frames than announced (frames skipped): the last line says how many, once."""
    lines = _progress_lines(caplog, [[0] * 30] * 3, 1000, 1.0, size=len)
    assert lines == ["draw: 90/1000 frames, 22.5 frames/s, took 0m 04s"]  # the clock's 4th tick: the end

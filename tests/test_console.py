"""The apps' console: dependency tips and hints are dropped, everything else still shows."""

from __future__ import annotations

import logging
import warnings

import pytest
from rich.console import Console

from bayesdrive.apps.summary import print_summary
from bayesdrive.console import quiet_dependencies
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

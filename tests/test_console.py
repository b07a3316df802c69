"""The apps' console: dependency tips and hints are dropped, everything else still shows."""

from __future__ import annotations

import logging
import warnings

import pytest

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

"""Console hygiene for the three apps: dependency tips and deprecation notices stay out of the run log."""

from __future__ import annotations

import logging
import warnings

# (logger, message prefix) pairs of dependency info lines that carry no information about the run.
_QUIET_LINES = (("lightning.pytorch.utilities.rank_zero", "💡 Tip:"),)
# Deprecations raised inside dependencies (not in bayesdrive): nothing a user of bayesdrive can act on.
_QUIET_WARNINGS = (
    r"(?s).*isinstance\(treespec, LeafSpec\)",
    # Lightning's hint on any machine with SLURM installed; jobs reach SLURM through hydra/launcher=slurm
    r"(?s)The `srun` command is available on your system but is not used",
)


class _DropPrefix(logging.Filter):
    def __init__(self, prefix: str) -> None:
        super().__init__()
        self.prefix = prefix

    def filter(self, record: logging.LogRecord) -> bool:
        return not str(record.msg).startswith(self.prefix)


def quiet_dependencies() -> None:
    for name, prefix in _QUIET_LINES:
        logging.getLogger(name).addFilter(_DropPrefix(prefix))
    for message in _QUIET_WARNINGS:
        warnings.filterwarnings("ignore", message=message)

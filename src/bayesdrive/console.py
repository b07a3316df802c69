"""Console hygiene for the three apps: dependency tips and deprecation notices stay out of the run log;
progress of long loops as log lines, which reach a run's log file where a terminal bar would not."""

from __future__ import annotations

import logging
import time
import warnings
from collections.abc import Callable, Iterable, Iterator
from typing import TypeVar

from bayesdrive.progress import _duration

T = TypeVar("T")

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


def progress_log(
    items: Iterable[T],
    total: int,
    what: str,
    logger: logging.Logger,
    unit: str = "frames",
    size: Callable[[T], int] = lambda _: 1,
    every_s: float = 10.0,
    clock: Callable[[], float] = time.monotonic,
) -> Iterator[T]:
    """Yield `items`, and log `<what>: done/total <unit>, <rate> <unit>/s, <time> left` at INFO when
    `every_s` seconds passed since the last line or another tenth of `total` is done, and once at the end.

    A rich bar draws only on a terminal; these lines also reach Hydra's `<app>.log` when the output is
    redirected (a batch job, SLURM). `size(item)` is how many units an item holds (a batch: its frames);
    an item counts as done when the next one is asked for, i.e. once the loop body has processed it.
    """
    start = last = clock()
    done = logged = 0
    for item in items:
        yield item
        done += size(item)
        now = clock()
        if (
            done >= total
            or now - last >= every_s
            or done * 10 // max(total, 1) > logged * 10 // max(total, 1)
        ):
            logger.info("%s: %s", what, _progress(done, total, unit, now - start))
            last, logged = now, done
    if logged != done:  # fewer than announced: the count reached, not a stale last line
        logger.info("%s: %s", what, _progress(done, total, unit, clock() - start, ended=True))


def _progress(done: int, total: int, unit: str, elapsed: float, ended: bool = False) -> str:
    """`1200/2988 frames, 31.2 frames/s, 0m 56s left` (at the end: `took ...`)."""
    rate = done / max(elapsed, 1e-9)
    ended = ended or done >= total
    tail = f"took {_duration(elapsed)}" if ended else f"{_duration((total - done) / rate)} left"
    return f"{done}/{total} {unit}, {rate:.1f} {unit}/s, {tail}"

"""Leak-free splits: whole drives, or contiguous time blocks with a gap between splits.

Consecutive frames at 10-20 Hz are near-duplicates, so a split drawn after shuffling frames leaks the
test set into training. Frames dropped for the gap get the split name "gap" and belong to no split.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bayesdrive.data.frames import SPLITS
from bayesdrive.errors import check
from bayesdrive.seeding import derived_seed

GAP = "gap"


@dataclass(frozen=True)
class SplitSpec:
    """`by`: drive or time. Ratios of train/val/test frames; time blocks of `block_s`, `gap_s` apart.

    `folds` = k > 1 (with `by: time`) is blocked cross-validation instead: each drive's time span is cut
    into k contiguous blocks; block `fold` is the test split, the next block (cyclically) validation,
    the rest training, `gap_s` dropped at every boundary between splits. One split of a short log is a
    noisy judge (its few blocks may steer much harder or softer than the rest); k folds use every block
    once as test data.
    """

    by: str = "time"
    ratios: tuple[float, float, float] = (0.7, 0.15, 0.15)
    block_s: float = 20.0
    gap_s: float = 2.0
    seed: int = 0
    folds: int = 0
    fold: int = 0

    def __post_init__(self) -> None:
        key = "data.source.split"
        check(self.by in ("drive", "time"), f"{key}.by", "drive or time", self.by)
        r = np.asarray(self.ratios, dtype=float)
        ok = r.shape == (3,) and bool((r >= 0).all()) and r.sum() > 0
        check(ok, f"{key}.ratios", "3 non-negative numbers with a positive sum", list(self.ratios))
        check(self.block_s > 0, f"{key}.block_s", "> 0", self.block_s)
        check(self.gap_s >= 0, f"{key}.gap_s", ">= 0", self.gap_s)
        if self.folds:
            check(self.folds >= 3, f"{key}.folds", "0 or >= 3", self.folds)
            check(self.by == "time", f"{key}.by", "time with folds >= 3", self.by)
            check(0 <= self.fold < self.folds, f"{key}.fold", f"in [0, {self.folds - 1}]", self.fold)


def _assign_units(sizes: np.ndarray, ratios: np.ndarray, seed: int, tag: str) -> np.ndarray:
    """Split index (0, 1, 2) per unit (drive or block): a seeded order, filled to the frame ratios."""
    rng = np.random.default_rng(derived_seed(seed, "split", tag))
    order = rng.permutation(len(sizes))
    target = np.cumsum(ratios / ratios.sum()) * sizes.sum()
    out = np.empty(len(sizes), dtype=np.int64)
    filled = 0.0
    for u in order:
        centre = filled + sizes[u] / 2  # a unit goes to the split its middle frame falls in
        out[u] = min(int(np.searchsorted(target, centre, side="right")), 2)
        filled += sizes[u]
    return out


def assign_splits(drive: np.ndarray, time_s: np.ndarray, spec: SplitSpec) -> np.ndarray:
    """Split name per frame (train, val, test or gap); stable for a given seed and data."""
    drive, time_s = np.asarray(drive), np.asarray(time_s, dtype=np.float64)
    ratios = np.asarray(spec.ratios, dtype=float)
    names = np.asarray([*SPLITS, GAP])
    drives, drive_of = np.unique(drive, return_inverse=True)
    if spec.by == "drive":
        sizes = np.bincount(drive_of, minlength=len(drives))
        return names[_assign_units(sizes, ratios, spec.seed, "drive")[drive_of]]
    split = np.empty(len(drive), dtype=np.int64)
    for d in range(len(drives)):
        rows = np.flatnonzero(drive_of == d)
        t = time_s[rows] - time_s[rows].min()
        s = _fold_units(t, spec) if spec.folds else _block_units(t, ratios, spec, str(drives[d]))
        order = np.argsort(t, kind="stable")
        split[rows[order]] = _drop_gaps(t[order], s[order], spec.gap_s)
    return names[split]


def _block_units(t: np.ndarray, ratios: np.ndarray, spec: SplitSpec, drive: str) -> np.ndarray:
    block = np.floor(t / spec.block_s).astype(np.int64)
    _, block = np.unique(block, return_inverse=True)
    return _assign_units(np.bincount(block), ratios, spec.seed, f"time:{drive}")[block]


def _fold_units(t: np.ndarray, spec: SplitSpec) -> np.ndarray:
    """Test for block `fold` of k equal time spans, validation for the next one, training elsewhere."""
    block = np.minimum((t / max(float(t.max()), 1e-9) * spec.folds).astype(np.int64), spec.folds - 1)
    return np.select([block == spec.fold, block == (spec.fold + 1) % spec.folds], [2, 1], 0)


def _drop_gaps(ts: np.ndarray, ss: np.ndarray, gap_s: float) -> np.ndarray:
    """Split 3 (gap) for every frame closer than gap_s after a frame of another split; time-sorted input."""
    keep = np.ones(len(ts), dtype=bool)
    last_t = {k: -np.inf for k in range(3)}
    for i in range(len(ts)):
        others = max(last_t[k] for k in range(3) if k != ss[i])
        if ts[i] - others < gap_s:
            keep[i] = False
        else:
            last_t[ss[i]] = ts[i]
    return np.where(keep, ss, 3)

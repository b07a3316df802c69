"""Splits never put near-duplicate frames on both sides: whole drives, or time blocks with a gap."""

import numpy as np
import pytest

from bayesdrive.data.splits import SplitSpec, assign_splits
from bayesdrive.errors import ConfigError


def frames(drives: int = 3, seconds: float = 600.0, hz: float = 20.0) -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(0.0, seconds, 1 / hz)
    return np.repeat([f"d{i}" for i in range(drives)], len(t)), np.tile(t + 1e9, drives)


def test_no_frame_of_one_split_within_the_gap_of_another() -> None:
    drive, time_s = frames()
    spec = SplitSpec(by="time", block_s=20.0, gap_s=2.0, seed=3)
    split = assign_splits(drive, time_s, spec)
    assert {"train", "val", "test", "gap"} == set(split)
    for d in np.unique(drive):
        on = (drive == d) & (split != "gap")
        t, s = time_s[on], split[on]
        for a in ("train", "val", "test"):
            for b in ("train", "val", "test"):
                if a < b and (s == a).any() and (s == b).any():
                    nearest = np.min(np.abs(t[s == a][:, None] - t[s == b][None, :]))
                    assert nearest >= 2.0, (d, a, b, nearest)


def test_ratios_are_met_and_stable_for_a_seed() -> None:
    drive, time_s = frames()
    spec = SplitSpec(by="time", ratios=(0.6, 0.2, 0.2), block_s=10.0, gap_s=1.0, seed=1)
    a, b = assign_splits(drive, time_s, spec), assign_splits(drive, time_s, spec)
    np.testing.assert_array_equal(a, b)
    kept = a[a != "gap"]
    for name, ratio in zip(("train", "val", "test"), (0.6, 0.2, 0.2), strict=True):
        assert np.mean(kept == name) == pytest.approx(ratio, abs=0.04)
    other = assign_splits(drive, time_s, SplitSpec(by="time", ratios=(0.6, 0.2, 0.2), block_s=10.0, seed=2))
    assert (other != a).any()


def test_by_drive_keeps_each_drive_in_one_split() -> None:
    drive, time_s = frames(drives=10, seconds=30.0)
    split = assign_splits(drive, time_s, SplitSpec(by="drive", ratios=(0.6, 0.2, 0.2), seed=0))
    for d in np.unique(drive):
        assert len(set(split[drive == d])) == 1
    assert sorted(np.unique(split)) == ["test", "train", "val"]
    assert np.mean(split == "train") == pytest.approx(0.6, abs=0.1)


def test_shuffled_frame_order_gives_the_same_split() -> None:
    drive, time_s = frames(drives=2, seconds=120.0)
    spec = SplitSpec(block_s=10.0, gap_s=1.0)
    perm = np.random.default_rng(0).permutation(len(drive))
    np.testing.assert_array_equal(
        assign_splits(drive, time_s, spec)[perm], assign_splits(drive[perm], time_s[perm], spec)
    )


@pytest.mark.parametrize(
    ("kwargs", "key"),
    [
        ({"by": "frame"}, "by"),
        ({"ratios": (0.5, 0.5)}, "ratios"),
        ({"block_s": 0.0}, "block_s"),
        ({"gap_s": -1.0}, "gap_s"),
        ({"folds": 2}, "folds"),
        ({"folds": 5, "by": "drive"}, "by"),
        ({"folds": 5, "fold": 5}, "fold"),
    ],
)
def test_bad_spec_names_its_config_key(kwargs: dict, key: str) -> None:
    with pytest.raises(ConfigError, match=f"^data.source.split.{key} must be "):
        SplitSpec(**kwargs)


def test_blocked_folds_use_every_block_once_as_test_and_the_next_as_validation() -> None:
    drive, time_s = frames(drives=2, seconds=100.0, hz=10.0)
    splits = [assign_splits(drive, time_s, SplitSpec(folds=5, fold=k, gap_s=1.0)) for k in range(5)]
    t = time_s - time_s.min()
    block = np.minimum((t / t.max() * 5).astype(int), 4)
    for k, split in enumerate(splits):
        assert set(block[split == "test"]) == {k}
        assert set(block[split == "val"]) == {(k + 1) % 5}
        assert set(block[split == "train"]) == set(range(5)) - {k, (k + 1) % 5}
        assert 0 < (split == "gap").mean() < 0.1  # only the first second after each boundary
    tested = np.stack([s == "test" for s in splits])
    assert tested.sum(axis=0).max() == 1 and tested.any(axis=0).mean() > 0.9

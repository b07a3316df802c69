"""The in-memory form every data source produces: uint8 frames, curvature labels and split tags."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from bayesdrive.errors import DataError

SPLITS = ("train", "val", "test")


@dataclass
class FrameSet:
    """Images (N, H, W, 3) uint8, labels (N,) curvature in 1/m (+ = left), split name per frame.

    `drive` and `time_s` identify where each frame came from; `tags` holds per-frame condition strings.
    A split name outside SPLITS (e.g. "gap") keeps a frame out of every split.
    """

    images: np.ndarray
    labels: np.ndarray
    split: np.ndarray
    drive: np.ndarray
    time_s: np.ndarray
    tags: dict[str, np.ndarray] = field(default_factory=dict)
    skipped: list[dict[str, str]] = field(default_factory=list)  # frames left out: {"origin", "reason"}

    def __post_init__(self) -> None:
        n = len(self.images)
        for name in ("labels", "split", "drive", "time_s"):
            if len(getattr(self, name)) != n:
                raise ValueError(f"FrameSet.{name} has {len(getattr(self, name))} rows, images have {n}")
        bad = np.flatnonzero(~np.isfinite(self.labels))
        if bad.size:
            raise DataError(f"label of frame {int(bad[0])} is not finite ({self.labels[bad[0]]})")

    def indices(self, split: str) -> np.ndarray:
        return np.flatnonzero(self.split == split)

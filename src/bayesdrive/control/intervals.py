"""Conformal half-widths of the network's command for the share rule, in the closed loop and on a log.

In parallel autonomy the person's command is recorded at every frame, so it is the label: on a recorded
drive the logged curvature, in the closed loop the simulated human's command. The score of a frame is
|label - prediction| / sigma (or the plain residual, `conformal.score`), the pool starts as the
checkpoint's validation frames (in time order), and the interval of frame t uses the labels of frames
< t - `conformal.delay` only. `FrameIntervals` keeps that rule one frame at a time for the closed loop,
where the next frame's label does not exist yet (`half_width` before the frame's command, `update`
after it); `sequence` runs the same tracker over a recorded drive with `run_tracker`.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from bayesdrive.conformal.online import (
    ConformalConfig,
    Tracker,
    build_tracker,
    half_widths,
    resolve_score,
    run_tracker,
    score_scale,
)
from bayesdrive.conformal.summary import time_order
from bayesdrive.errors import ConfigError


@dataclass
class FrameIntervals:
    """One tracker at `level`, calibrated on the validation frames `calibration` (target, mean, var, and
    drive and time_s where known); `start` before each drive."""

    cfg: ConformalConfig
    calibration: dict[str, np.ndarray]
    level: float
    score: str = field(init=False)  # normalized or residual: what `cfg.score` resolves to on the pool
    pool: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        cal = self.calibration
        if not len(cal["target"]):
            raise ConfigError(f"conformal.kind={self.cfg.kind} needs validation frames to calibrate on; none")
        if "time_s" in cal and "drive" in cal:  # the pool forgets the oldest validation frames first
            order = time_order(np.asarray(cal["drive"]), np.asarray(cal["time_s"]))
            cal = {k: np.asarray(v)[order] for k, v in cal.items()}
        self.calibration = cal
        self._score_by(resolve_score(self.cfg.score, cal["var"]))
        self.start()

    def _score_by(self, score: str) -> None:
        self.score = score
        cal = self.calibration
        residual = np.abs(np.asarray(cal["target"], dtype=np.float64) - np.asarray(cal["mean"]))
        self.pool = residual / score_scale(cal["var"], score)

    def start(self) -> None:
        """A fresh tracker for a new drive: its pool is the validation frames' again."""
        self.tracker: Tracker = build_tracker(self.cfg, self.pool, self.level)
        self._pending: deque[tuple[float, float]] = deque()
        self._frame: tuple[float, float] | None = None  # (q, sigma) of the frame awaiting its label

    def sigma(self, var: np.ndarray | float) -> np.ndarray:
        return score_scale(np.atleast_1d(np.asarray(var, dtype=np.float64)), self.score)

    def half_width(self, var: float) -> float:
        """This frame's half-width: its threshold, from the labels of frames < t - delay, times its sigma."""
        if self._frame is not None:
            raise RuntimeError("FrameIntervals.update must follow each half_width (the frame's label)")
        q, sigma = float(self.tracker.threshold()), float(self.sigma(var)[0])
        self._frame = (q, sigma)
        return float(half_widths(np.array([q]), np.array([sigma]))[0])

    def update(self, label: float, prediction: float) -> None:
        """The frame has passed and its label is known; the tracker learns that of frame t - delay."""
        if self._frame is None:
            raise RuntimeError("FrameIntervals.half_width must precede each update")
        q, sigma = self._frame
        self._frame = None
        self._pending.append((abs(float(label) - float(prediction)) / sigma, q))
        if len(self._pending) > self.cfg.delay:
            self.tracker.update(*self._pending.popleft())

    def sequence(
        self, label: np.ndarray, prediction: np.ndarray, var: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """(half-width, held) per frame of a recorded sequence in time order, one tracker along it."""
        score = resolve_score(self.cfg.score, self.calibration["var"], var)
        if score != self.score:  # auto, and a frame without variance: the residual, pool included
            self._score_by(score)
        self.start()
        sigma = score_scale(np.asarray(var, dtype=np.float64), score)
        scores = np.abs(np.asarray(label, dtype=np.float64) - np.asarray(prediction)) / sigma
        q = run_tracker(self.tracker, scores, self.cfg.delay)
        self.start()
        return half_widths(q, sigma), scores <= q

    def summary(self, held: np.ndarray, half_width: np.ndarray) -> dict[str, Any]:
        """What a record keeps: the tracker, how often the label fell inside, how wide the interval was."""
        bounded = np.isfinite(half_width)
        return {
            "kind": self.cfg.kind,
            "level": self.level,
            "delay": self.cfg.delay,
            "score": self.score,
            "coverage": float(np.mean(held)) if len(held) else None,
            "unbounded": float(np.mean(~bounded)) if len(held) else None,
            "mean_half_width": float(np.mean(half_width[bounded])) if bounded.any() else None,
        }


def covered(label: np.ndarray, prediction: np.ndarray, half_width: np.ndarray) -> np.ndarray:
    """Whether each label lies inside its interval (an unbounded one holds every label)."""
    return np.abs(np.asarray(label, dtype=np.float64) - np.asarray(prediction)) <= np.asarray(half_width)

"""Conformal intervals along a drive, in time order: a threshold on a nonconformity score per frame.

The score of a frame is |y - mu| / sigma (the method's own sigma: every method has one) or |y - mu| where
the predictive has no variance (`dropout=none` without a noise term); the interval is mu +- q_t sigma_t.
The validation frames' scores are the calibration pool. Trackers (`conformal.kind`):

- `split`: q = the pool's ceil((n + 1)(1 - alpha))-th smallest score, fixed (valid when the road ahead
  is exchangeable with the validation block; nothing adapts);
- `aci` (Gibbs & Candes 2021): q_t is the pool quantile at a level alpha_t that moves with each frame's
  miss, alpha_{t+1} = alpha_t + gamma (alpha - err_t); alpha_t <= 0 gives an unbounded interval. Its
  pool is the `conformal.pool_size` most recent scores: the validation frames', then each frame's as its
  label arrives, so the quantile follows the road and the level only corrects what remains;
- `dtaci` (Gibbs & Candes 2022): several ACI experts (one pool), one per gamma of `conformal.steps`,
  weighted by exponential weights on the pinball loss of the level beta_t each frame needed;
- `pid` (Angelopoulos, Candes & Tibshirani 2023, the P term: quantile tracking): q_{t+1} = q_t + eta B_t
  (err_t - alpha), B_t the largest of the last `conformal.interval` scores (their adaptive rate), so eta
  has no unit whatever the score; q starts at the split threshold (the pool's largest score where the
  pool is too small for the level).

In parallel autonomy the person's command is recorded at every frame, so a frame's label is known once it
has passed; with `conformal.delay` = d it arrives d frames late. The interval of frame t uses the labels of
frames < t - d only (`run_tracker`), whatever the tracker.
"""

from __future__ import annotations

import bisect
import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from bayesdrive.errors import DataError, check

KINDS = ("none", "split", "aci", "dtaci", "pid")
SCORES = ("auto", "normalized", "residual")


@dataclass
class ConformalConfig:
    """The `conformal` group (conf/conformal): which tracker, at which levels, and how its summary reads."""

    kind: str = "none"  # one of KINDS
    levels: list[float] = field(default_factory=lambda: [0.68, 0.95])  # target coverages
    step: float = 0.05  # aci: gamma; pid: eta (relative to the largest recent score)
    steps: list[float] = field(  # dtaci: the experts' gammas (Gibbs & Candes 2022's grid)
        default_factory=lambda: [0.001, 0.002, 0.004, 0.008, 0.016, 0.032, 0.064, 0.128]
    )
    pool_size: int = 1000  # aci, dtaci: the most recent scores their quantile reads
    interval: int = 100  # dtaci: the local interval I its eta and sigma are tuned for; pid: B_t's window
    delay: int = 0  # frames a label arrives late
    score: str = "auto"  # auto | normalized | residual (auto: residual where a variance is 0)
    window_s: float = 10.0  # sliding window of the worst- and 5th-percentile coverage, seconds of driving

    def __post_init__(self) -> None:
        check(self.kind in KINDS, "conformal.kind", f"one of {', '.join(KINDS)}", self.kind)
        levels = list(self.levels)
        check(
            bool(levels) and all(0.0 < v < 1.0 for v in levels),
            "conformal.levels",
            "a list of levels in (0, 1)",
            levels,
        )
        check(self.step > 0, "conformal.step", "> 0", self.step)
        steps = list(self.steps)
        check(bool(steps) and all(g > 0 for g in steps), "conformal.steps", "a list of values > 0", steps)
        check(self.pool_size >= 1, "conformal.pool_size", ">= 1", self.pool_size)
        check(self.interval >= 1, "conformal.interval", ">= 1", self.interval)
        check(self.delay >= 0, "conformal.delay", ">= 0", self.delay)
        check(self.score in SCORES, "conformal.score", f"one of {', '.join(SCORES)}", self.score)
        check(self.window_s > 0, "conformal.window_s", "> 0", self.window_s)


def score_scale(var: np.ndarray, score: str) -> np.ndarray:
    """sigma_t of the score |y - mu| / sigma_t: the predictive's sigma, or 1 for the plain residual."""
    var = np.asarray(var, dtype=np.float64)
    if score == "residual":
        return np.ones_like(var)
    if np.any(~(var > 0)):
        raise DataError(
            "conformal.score=normalized needs a positive variance on every frame; "
            "conformal.score=residual (or auto) scores |y - mu|"
        )
    return np.sqrt(var)


def resolve_score(score: str, *variances: np.ndarray) -> str:
    """auto: normalized where every variance (pool and sequence) is positive, else the plain residual."""
    if score != "auto":
        return score
    return "normalized" if all(np.all(np.asarray(v) > 0) for v in variances) else "residual"


def conformal_quantile(pool: Sequence[float], alpha: float) -> float:
    """Split conformal's threshold at miscoverage `alpha` on the sorted `pool`: its k-th smallest score,
    k = ceil((n + 1)(1 - alpha)); inf where k > n (the interval is unbounded), -inf where k < 1 (empty)."""
    n = len(pool)
    k = math.ceil((n + 1) * (1.0 - alpha) - 1e-9)
    if k > n:
        return math.inf
    return float(pool[k - 1]) if k >= 1 else -math.inf


class Tracker(Protocol):
    def threshold(self) -> float:
        """q for the next frame, from the outcomes seen so far."""

    def update(self, score: float, threshold: float) -> None:
        """A frame's label has arrived: its score against the threshold it was given."""


@dataclass
class Split:
    q: float

    def threshold(self) -> float:
        return self.q

    def update(self, score: float, threshold: float) -> None:
        pass


class Pool:
    """The most recent `size` scores, kept sorted: a quantile or a rank is a bisection, an arrival a shift."""

    def __init__(self, scores: Sequence[float], size: int) -> None:
        self.recent = deque(float(s) for s in list(scores)[-size:])
        self.sorted = sorted(self.recent)
        self.size = size

    def quantile(self, alpha: float) -> float:
        return conformal_quantile(self.sorted, alpha)

    def level_needed(self, score: float) -> float:
        """beta: the largest miscoverage whose interval still holds `score` (open at beta)."""
        return 1.0 - bisect.bisect_left(self.sorted, score) / (len(self.sorted) + 1)

    def add(self, score: float) -> None:
        bisect.insort(self.sorted, score)
        self.recent.append(score)
        if len(self.recent) > self.size:
            del self.sorted[bisect.bisect_left(self.sorted, self.recent.popleft())]


@dataclass
class ACI:
    pool: Pool
    alpha: float
    gamma: float
    alpha_t: float = math.nan
    history: list[float] = field(default_factory=list, repr=False)  # alpha_t of every frame

    def __post_init__(self) -> None:
        self.alpha_t = self.alpha

    def threshold(self) -> float:
        self.history.append(self.alpha_t)
        return self.pool.quantile(self.alpha_t)

    def update(self, score: float, threshold: float) -> None:
        self.alpha_t += self.gamma * (self.alpha - float(score > threshold))
        self.pool.add(score)


@dataclass
class DtACI:
    """Gibbs & Candes 2022, Algorithm 1 with the weighted-mean level; eta and sigma tuned for `interval`."""

    pool: Pool
    alpha: float
    gammas: np.ndarray
    interval: int
    alphas: np.ndarray = field(init=False)
    weights: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        a, k, i = self.alpha, len(self.gammas), self.interval
        self.alphas = np.full(k, a)
        self.weights = np.ones(k)
        spread = (1 - a) ** 2 * a**3 + a**2 * (1 - a) ** 3
        self.eta = math.sqrt(3 / i) * math.sqrt((math.log(k * i) + 2) / spread)
        self.sigma = 1 / (2 * i)

    def threshold(self) -> float:
        return self.pool.quantile(float(self.weights @ self.alphas / self.weights.sum()))

    def update(self, score: float, threshold: float) -> None:
        diff = self.pool.level_needed(score) - self.alphas
        w = self.weights * np.exp(-self.eta * (self.alpha * diff - np.minimum(0.0, diff)))
        self.weights = (1 - self.sigma) * w / w.sum() + self.sigma / len(w)
        misses = np.array([score > self.pool.quantile(a) for a in self.alphas], dtype=float)
        self.alphas = self.alphas + self.gammas * (self.alpha - misses)
        self.pool.add(score)


@dataclass
class QuantileTracker:
    """The P term of conformal PID control: the threshold itself steps up on a miss, down on a hit, by
    `eta` times the largest of the `recent` scores (their adaptive learning rate: the step has the
    scores' unit and grows where they surge)."""

    q: float
    alpha: float
    eta: float
    recent: deque[float]

    def threshold(self) -> float:
        return self.q

    def update(self, score: float, threshold: float) -> None:
        self.q += self.eta * max(self.recent) * (float(score > threshold) - self.alpha)
        self.recent.append(score)


def build_tracker(cfg: ConformalConfig, calibration: np.ndarray, level: float) -> Tracker:
    """The tracker of `cfg.kind` for one target level, calibrated on the validation scores (time order)."""
    alpha = 1.0 - level
    pool = np.sort(calibration)
    q_split = conformal_quantile(pool, alpha)
    if cfg.kind == "aci":
        return ACI(Pool(calibration, cfg.pool_size), alpha, cfg.step)
    if cfg.kind == "dtaci":
        steps = np.asarray(cfg.steps, dtype=np.float64)
        return DtACI(Pool(calibration, cfg.pool_size), alpha, steps, cfg.interval)
    if cfg.kind == "pid":  # any start keeps its guarantee: a pool too small for the level starts at its max
        recent = deque(calibration[-cfg.interval :], maxlen=cfg.interval)
        return QuantileTracker(min(q_split, float(pool[-1])), alpha, cfg.step, recent)
    return Split(q_split)


def half_widths(q: np.ndarray, sigma: np.ndarray) -> np.ndarray:
    """q_t sigma_t in 1/m: inf where the interval is unbounded, 0 where the threshold is below 0 (empty)."""
    q, sigma = np.asarray(q, dtype=np.float64), np.asarray(sigma, dtype=np.float64)
    with np.errstate(invalid="ignore"):
        return np.where(np.isinf(q) & (q > 0), np.inf, np.maximum(q, 0.0) * sigma)


def run_tracker(tracker: Tracker, scores: np.ndarray, delay: int = 0) -> np.ndarray:
    """The threshold of each frame of a time-ordered sequence; frame t uses labels of frames < t - delay."""
    q = np.empty(len(scores))
    for t in range(len(scores)):
        q[t] = tracker.threshold()
        if t >= delay:
            tracker.update(float(scores[t - delay]), float(q[t - delay]))
    return q

"""One split's online conformal intervals and the numbers that say whether they held along the drive.

`conformal_split` takes a split's predictions (any frame order, with drive and time per frame) and the
validation predictions that calibrate it; it orders the frames by (drive, time), runs the tracker per
level, and returns the per-frame half-widths and hits (in the caller's frame order) with the summary that
metrics.json keeps under `conformal`: long-run coverage, the worst and 5th-percentile coverage over a
sliding window of `window_s` seconds (inside one stretch of one drive, complete ones only), the mean
half-width (an unbounded interval counted as wide as the largest score seen makes it; `unbounded_*` says
how often) and its ratio to the static split interval and to an oracle static interval fitted on the
split itself, and the frames it takes after the worst window to cover at the target again. The static
split interval's and the raw MC (Gaussian) interval's coverage stand beside them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.special import ndtri

from bayesdrive.conformal.online import (
    ConformalConfig,
    build_tracker,
    conformal_quantile,
    half_widths,
    resolve_score,
    run_tracker,
    score_scale,
)
from bayesdrive.errors import ConfigError, DataError


def level_key(level: float) -> str:
    """0.95 -> "95": the suffix of every per-level key, as in `coverage_95`."""
    return f"{round(level * 100):d}"


def time_order(drive: np.ndarray, time_s: np.ndarray) -> np.ndarray:
    """Frame order by (drive, time): how a drive's labels arrive. A frame without a time is refused."""
    time_s = np.asarray(time_s, dtype=np.float64)
    bad = np.flatnonzero(~np.isfinite(time_s))
    if bad.size:
        raise DataError(
            f"frame {int(bad[0])} (drive {drive[bad[0]]!s}) has no time stamp (time_s={time_s[bad[0]]}): "
            "conformal calibration reads a drive in time order"
        )
    return np.lexsort((time_s, drive))


def check_time_order(drive: np.ndarray, time_s: np.ndarray) -> None:
    """One line naming the first frame where a sequence given in order runs backwards in time, or returns
    to a drive it had left."""
    drive, time_s = np.asarray(drive), np.asarray(time_s, dtype=np.float64)
    same = drive[1:] == drive[:-1]
    back = np.flatnonzero(same & (time_s[1:] < time_s[:-1]))
    if back.size:
        i = int(back[0]) + 1
        raise DataError(
            f"frames are not in time order: frame {i} (drive {drive[i]!s}, t={time_s[i]:g} s) follows "
            f"t={time_s[i - 1]:g} s; order them by (drive, time) first"
        )
    starts = drive[np.r_[True, ~same]]
    _, first, counts = np.unique(starts, return_index=True, return_counts=True)
    if np.any(counts > 1):
        name = starts[first[np.flatnonzero(counts > 1)[0]]]
        raise DataError(f"frames are not in time order: drive {name!s} resumes after another drive")


def stretches(drive: np.ndarray, time_s: np.ndarray, window_s: float) -> np.ndarray:
    """First frame of each stretch of road (time order): a new drive, or a pause longer than the window
    (a blocked split's next block): a window never spans two stretches."""
    drive, time_s = np.asarray(drive), np.asarray(time_s, dtype=np.float64)
    new = (drive[1:] != drive[:-1]) | (np.diff(time_s) > window_s)
    return np.flatnonzero(np.r_[True, new])


def window_coverage(held: np.ndarray, drive: np.ndarray, time_s: np.ndarray, window_s: float) -> np.ndarray:
    """Coverage over the `window_s` seconds ending at each frame (in time order); NaN where its stretch
    (`stretches`) has not yet run that long."""
    out = np.full(len(held), np.nan)
    starts = stretches(drive, time_s, window_s)
    for a, b in zip(starts, np.r_[starts[1:], len(held)], strict=True):
        t, hits = time_s[a:b], np.r_[0.0, np.cumsum(held[a:b])]
        first = np.searchsorted(t, t - window_s, side="right")
        complete = t - t[0] >= window_s - 1e-9
        i = np.flatnonzero(complete)
        out[a + i] = (hits[i + 1] - hits[first[i]]) / (i + 1 - first[i])
    return out


def oracle_quantile(scores: np.ndarray, level: float) -> float:
    """The smallest static threshold that covers `level` of these very scores: hindsight, not a method."""
    return float(np.sort(scores)[max(0, int(np.ceil(len(scores) * level - 1e-9)) - 1)])


def recovery_frames(rolling: np.ndarray, level: float) -> int | None:
    """Frames from the worst window until a window covers at `level` again (None: it never does)."""
    if np.all(np.isnan(rolling)):
        return None
    worst = int(np.nanargmin(rolling))
    later = np.flatnonzero(rolling[worst:] >= level - 1e-12)
    return int(later[0]) if later.size else None


@dataclass
class LevelResult:
    half_width: np.ndarray  # 1/m, time order; inf where the interval is unbounded
    held: np.ndarray  # bool, time order
    rolling: np.ndarray  # window coverage ending at each frame (NaN: window not complete)


def conformal_split(
    cfg: ConformalConfig, split: dict[str, np.ndarray], calibration: dict[str, np.ndarray]
) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """(per-frame arrays in `split`'s frame order, the metrics.json summary): `split` is read in
    (drive, time) order. It holds target, mean, var (the recalibrated variance), drive and time_s per
    frame; `calibration` target, mean and var of the validation frames (and their drive and time_s, if
    known)."""
    missing = [k for k in ("drive", "time_s") if k not in split]
    if missing:
        raise DataError(
            f"conformal intervals read a drive in time order: the frames have no {', '.join(missing)}"
        )
    order = time_order(split["drive"], split["time_s"])
    if "time_s" in calibration:  # the pool forgets the oldest validation frames first
        first = time_order(calibration["drive"], calibration["time_s"])
        calibration = {k: np.asarray(v)[first] for k, v in calibration.items()}
    seq = {k: np.asarray(v)[order] for k, v in split.items()}
    arrays, summary = conformal_sequence(cfg, seq, calibration)
    inverse = np.empty_like(order)
    inverse[order] = np.arange(len(order))
    return {k: v[inverse] for k, v in arrays.items()}, summary


def conformal_sequence(
    cfg: ConformalConfig, seq: dict[str, np.ndarray], calibration: dict[str, np.ndarray]
) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """`conformal_split` of a sequence already in time order (refused in one line if it is not)."""
    if not len(calibration["target"]):
        raise ConfigError(
            f"conformal.kind={cfg.kind} needs validation frames to calibrate on; there are none"
        )
    check_time_order(seq["drive"], seq["time_s"])
    check_window(cfg.window_s, seq["drive"], seq["time_s"])
    score = resolve_score(cfg.score, calibration["var"], seq["var"])
    calibration_scores = _scores(calibration, score)
    pool = np.sort(calibration_scores)
    sigma = score_scale(seq["var"], score)
    scores = np.abs(seq["target"] - seq["mean"]) / sigma
    step = list(cfg.steps) if cfg.kind == "dtaci" else cfg.step if cfg.kind in ("aci", "pid") else None
    summary: dict[str, Any] = {"kind": cfg.kind, "score": score, "step": step, "delay": cfg.delay}
    summary |= {"window_s": cfg.window_s, "n": len(scores)}
    arrays: dict[str, np.ndarray] = {}
    for level in cfg.levels:
        key = level_key(level)
        q = run_tracker(build_tracker(cfg, calibration_scores, level), scores, cfg.delay)
        result = _level_result(q, scores, sigma, seq, cfg.window_s)
        arrays[f"conformal_half_width_{key}"] = result.half_width
        arrays[f"conformal_held_{key}"] = result.held
        summary |= _level_summary(key, level, result, pool, scores, sigma, seq, cfg.window_s)
    return arrays, summary


def check_window(window_s: float, drive: np.ndarray, time_s: np.ndarray, split: str = "the split") -> None:
    """The sliding window must fit in one stretch of the split (`stretches`), or no window is complete."""
    order = time_order(drive, time_s)
    drive, time_s = np.asarray(drive)[order], np.asarray(time_s, dtype=np.float64)[order]
    bounds = np.r_[stretches(drive, time_s, window_s), len(time_s)]
    longest = max(
        (time_s[b - 1] - time_s[a] for a, b in zip(bounds[:-1], bounds[1:], strict=True)), default=0.0
    )
    if window_s > longest:
        raise ConfigError(
            f"conformal.window_s={window_s:g} is longer than the longest stretch of {split} ({longest:.2f} s)"
        )


def _scores(arrays: dict[str, np.ndarray], score: str) -> np.ndarray:
    return np.abs(np.asarray(arrays["target"]) - np.asarray(arrays["mean"])) / score_scale(
        arrays["var"], score
    )


def _level_result(
    q: np.ndarray, scores: np.ndarray, sigma: np.ndarray, seq: dict[str, np.ndarray], window_s: float
) -> LevelResult:
    held = scores <= q
    half_width = half_widths(q, sigma)
    return LevelResult(
        half_width, held, window_coverage(held.astype(float), seq["drive"], seq["time_s"], window_s)
    )


def _level_summary(
    key: str,
    level: float,
    result: LevelResult,
    pool: np.ndarray,
    scores: np.ndarray,
    sigma: np.ndarray,
    seq: dict[str, np.ndarray],
    window_s: float,
) -> dict[str, Any]:
    bounded = np.isfinite(result.half_width)
    # an unbounded interval counts as wide as the largest score seen (validation or split) would make it
    cap = max(float(pool[-1]), float(np.max(scores)))
    half_width = np.where(bounded, result.half_width, cap * sigma)
    width = float(np.mean(half_width))

    def relative(q_static: float) -> float | None:
        static = float(np.mean(min(q_static, cap) * sigma))
        return width / static if static > 0 else None

    q_split = conformal_quantile(pool, 1.0 - level)
    split_held = (scores <= q_split).astype(float)
    split_rolling = window_coverage(split_held, seq["drive"], seq["time_s"], window_s)
    z = float(ndtri(0.5 + level / 2))
    mc_held = np.abs(seq["target"] - seq["mean"]) <= z * np.sqrt(np.maximum(seq["var"], 0.0))
    return {
        f"coverage_{key}": float(np.mean(result.held)),
        f"window_min_{key}": float(np.nanmin(result.rolling)),
        f"window_p05_{key}": float(np.nanpercentile(result.rolling, 5)),
        f"half_width_{key}": width,
        f"unbounded_{key}": float(np.mean(~bounded)),
        f"width_vs_split_{key}": relative(q_split),
        f"width_vs_oracle_{key}": relative(oracle_quantile(scores, level)),
        f"recovery_frames_{key}": recovery_frames(result.rolling, level),
        f"split_coverage_{key}": float(np.mean(split_held)),
        f"split_window_min_{key}": float(np.nanmin(split_rolling)),
        f"mc_coverage_{key}": float(np.mean(mc_held)),
    }

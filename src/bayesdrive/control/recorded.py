"""Shared control on recorded frames, built once for `drive.py task=replay` and `evaluate.py`.

On a recorded drive the car's path is the logged one: a simulated human tracks the logged command drive
by drive (`track_drives`), and the blend is scored against the logged command for every kappa
(`kappa_rows`), or every tolerance of the conformal rule (`tolerance_rows`); `rule_rows` scores any
rule, and `at_share` sets a rule's knob so that its mean share on the replay is a given one, so the rules
compare at equal human effort. Where the data marks corrupted frames (`corrupted_frames`), every row also
says how fast the rule handed over once a corrupted stretch began (`Stretches`). kappa is unitless
everywhere: the share is computed from Var / `var_unit`, where `var_unit` is the square of the network's
label scale (the RMS curvature it was trained on), so kappa = 1 hands over fully once the network is as
unsure as the signal is large. A kappa in m^2 against the raw variance (1/m^2), as older evaluations
used, is kappa_unitless / label_scale^2.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from bayesdrive.control.blend import Blend, ConformalShare, EitherShare, NoveltyShare, ShareRule
from bayesdrive.control.humans import SimulatedHuman
from bayesdrive.control.metrics import count_runs
from bayesdrive.data.corruptions import as_corruption, drive_clock
from bayesdrive.data.frames import FrameSet
from bayesdrive.errors import ConfigError
from bayesdrive.metrics.uncertainty import rmse

FALLBACK_DT = 0.05  # s, for a drive whose time stamps say nothing (one frame, or all equal)
ROW_KEYS = ("kappa", "tolerance", "level", "delta", "score", "target_share")  # null where not the rule's
HANDED_OVER = 0.5  # s at or above this: the human has the car (the latency's end)


def frame_dt(times: np.ndarray, hz: float | None = None) -> float:
    """The step of one drive: 1 / `hz` where given, else the median time-stamp step."""
    if hz:
        return 1.0 / float(hz)
    steps = np.diff(times)
    return float(np.median(steps)) if len(steps) and np.median(steps) > 0 else FALLBACK_DT


def track_drives(
    human: SimulatedHuman,
    target: np.ndarray,
    drives: Sequence[np.ndarray],
    times: np.ndarray,
    seed_of: Callable[[int, np.ndarray], int],
    hz: float | None = None,
) -> np.ndarray:
    """The human's command per frame: `drives` are rows of `target` in time order, one array per drive."""
    u_human = np.empty(len(target))
    for n, rows in enumerate(drives):
        u_human[rows], _ = human.track(target[rows], frame_dt(times[rows], hz), seed_of(n, rows))
    return u_human


def kappa_rows(
    target: np.ndarray,
    mean: np.ndarray,
    var: np.ndarray,
    human: np.ndarray,
    kappas: Sequence[float],
    *,
    var_unit: float,
    mode: str = "variance",
    intervention: tuple[float, int] | None = None,
) -> list[dict[str, Any]]:
    """Per kappa: RMSE/MAE of the blended command against the recorded one, mean share, interventions.

    `var_unit` (1/m)^2 is required, as in `ShareRule`: kappa is unitless only against the label scale^2.

    `rmse_same_effort` blends with the constant share mean(s) instead: where the variance tells which frames
    to hand over, `rmse` is below it; where it does not, the uncertainty bought nothing over a fixed split.
    `intervention` (threshold, steps) counts runs of s > threshold longer than `steps`.
    """
    rules = [ShareRule(kappa=float(kappa), mode=mode, var_unit=var_unit) for kappa in kappas]
    return rule_rows(target, mean, human, rules, {"var": var}, intervention=intervention)[0]


def tolerance_rows(
    target: np.ndarray,
    mean: np.ndarray,
    half_width: np.ndarray,
    human: np.ndarray,
    tolerances: Sequence[float],
    *,
    level: float,
    intervention: tuple[float, int] | None = None,
) -> list[dict[str, Any]]:
    """`kappa_rows` of the conformal rule: per tolerance (1/m), s = 1 where `half_width` exceeds it.

    The columns are the kappa rows' (kappa null), so both rules read side by side at equal mean share.
    """
    rules = [ConformalShare(tolerance=float(tolerance), level=level) for tolerance in tolerances]
    return rule_rows(target, mean, human, rules, {"half_width": half_width}, intervention=intervention)[0]


def rule_rows(
    target: np.ndarray,
    mean: np.ndarray,
    human: np.ndarray,
    rules: Sequence[Blend],
    values: Mapping[str, np.ndarray],
    *,
    intervention: tuple[float, int] | None = None,
    stretches: Stretches | None = None,
    target_share: float | None = None,
) -> tuple[list[dict[str, Any]], list[np.ndarray]]:
    """One row per rule (its knobs, policy and scores; with `stretches` its hand-over latency and its
    share inside and outside them) and its s per frame; `values` holds what the rules read (READINGS)."""
    rows, shares = [], []
    for rule in rules:
        u, s = rule.blend(mean, human, rule.reading(values))
        named = {k: v for k, v in rule.fields().items() if k in ROW_KEYS}
        row = {"share": rule.mode} | dict.fromkeys(ROW_KEYS) | named | {"target_share": target_share}
        row |= {"policy": rule.policy} | _scores(target, mean, human, u, s, intervention)
        rows.append(row | ({} if stretches is None else stretches.handover(s)))
        shares.append(s)
    return rows, shares


def at_share(
    make: Callable[[float], Blend], knobs: np.ndarray, values: Mapping[str, np.ndarray], target: float
) -> Blend:
    """`make(knob)` for the knob whose mean share on `values` is the largest one at most `target`.

    `knobs` are sorted so that the share rises along them, and the first one's share is <= target (a
    rule's network-only end): a bisection, so each rule is read at the same human effort as the others.
    """

    def share(i: int) -> float:
        rule = make(float(knobs[i]))
        return float(np.mean(rule.share(rule.reading(values))))

    lo, hi = 0, len(knobs) - 1
    if share(hi) <= target:
        return make(float(knobs[hi]))
    while hi - lo > 1:
        mid = (lo + hi) // 2
        lo, hi = (mid, hi) if share(mid) <= target else (lo, mid)
    return make(float(knobs[lo]))


def equal_share_rules(
    values: Mapping[str, np.ndarray], target: float, *, mode: str, var_unit: float, level: float, score: str
) -> list[Blend]:
    """Every rule `values` can feed, each at mean share `target` (`at_share`): kappa * Var, the conformal
    tolerance, the novelty delta, and either with both parts at one share that makes the union's `target`."""
    rules: list[Blend] = []
    if "var" in values:
        kappas = np.concatenate([[0.0], np.geomspace(1e-6, 1e9, 15001), [math.inf]])
        rules.append(at_share(lambda k: ShareRule(k, var_unit, mode), kappas, values, target))
    if "half_width" in values:  # the share rises as the tolerance falls through the frames' half-widths
        width = np.asarray(values["half_width"], dtype=np.float64)
        tolerances = np.concatenate([[math.inf], np.unique(width[np.isfinite(width) & (width > 0)])[::-1]])

        def conformal(q: float) -> Blend:
            return at_share(lambda t: ConformalShare(t, level), tolerances, values, q)

        rules.append(conformal(target))
    if "novelty_p" in values:  # ... and as delta rises through the frames' p-values
        p = np.unique(np.asarray(values["novelty_p"], dtype=np.float64))
        deltas = np.concatenate([[0.0], p[p < 1]])

        def novelty(q: float) -> Blend:
            return at_share(lambda d: NoveltyShare(d, score), deltas, values, q)

        rules.append(novelty(target))
        if "half_width" in values:

            def either(q: float) -> Blend:
                return EitherShare(novelty(q), conformal(q))  # type: ignore[arg-type]

            rules.append(at_share(either, np.linspace(0.0, 1.0, 1001), values, target))
    return rules


@dataclass(frozen=True)
class Stretches:
    """The corrupted stretches of a replay: runs of corrupted frames inside one drive, as [start, stop)
    rows of the replay's frame order, and each frame's time on its drive's clock (s)."""

    corrupted: np.ndarray
    times: np.ndarray
    runs: tuple[tuple[int, int], ...]

    @classmethod
    def of(cls, corrupted: np.ndarray, times: np.ndarray, drives: Sequence[np.ndarray]) -> Stretches:
        """`drives`: each drive's rows of the replay, in time order."""
        corrupted = np.asarray(corrupted, dtype=bool)
        runs: list[tuple[int, int]] = []
        for rows in drives:
            edges = np.diff(np.concatenate([[0], corrupted[rows].astype(int), [0]]))
            starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
            runs += [(int(rows[a]), int(rows[b - 1]) + 1) for a, b in zip(starts, stops, strict=True)]
        return cls(corrupted, np.asarray(times, dtype=np.float64), tuple(runs))

    def handover(self, s: np.ndarray) -> dict[str, Any]:
        """`latencies_s`: per stretch, the time from its first frame to its first frame with s >=
        HANDED_OVER (null: not handed over inside it); `latency_s` the longest (null if one was missed);
        `share_in` and `share_out`: mean s on corrupted and on clean frames. All null without a stretch."""
        if not self.runs:
            return dict.fromkeys(("latency_s", "latencies_s", "missed", "share_in", "share_out"))
        latencies: list[float | None] = []
        for start, stop in self.runs:
            handed = np.flatnonzero(s[start:stop] >= HANDED_OVER)
            delay = float(self.times[start + handed[0]] - self.times[start]) if len(handed) else None
            latencies.append(None if delay is None else round(delay, 6))  # no float noise of the clock
        missed = sum(v is None for v in latencies)
        clean = ~self.corrupted
        return {
            "latency_s": None if missed else max(latencies),  # type: ignore[type-var]
            "latencies_s": latencies,
            "missed": missed,
            "share_in": float(np.mean(s[self.corrupted])),
            "share_out": float(np.mean(s[clean])) if clean.any() else None,
        }


def corrupted_frames(frames: FrameSet, source: Mapping[str, Any] | None) -> np.ndarray:
    """Which frames the data source's `corruption` (bayesdrive.data.corruptions) changed: those its
    window [start_s, end_s) holds on their drive's clock, the predicate the source corrupts by; none
    where the source corrupts nothing."""
    corruption = as_corruption(None if source is None else source.get("corruption"))
    if corruption is None:
        return np.zeros(len(frames.labels), dtype=bool)
    return corruption.inside(drive_clock(frames.drive, frames.time_s))


def _scores(
    target: np.ndarray,
    mean: np.ndarray,
    human: np.ndarray,
    u: np.ndarray,
    s: np.ndarray,
    intervention: tuple[float, int] | None,
) -> dict[str, Any]:
    fixed = (1.0 - s.mean()) * mean + s.mean() * human
    row = {
        "rmse": rmse(target, u),
        "mae": float(np.mean(np.abs(u - target))),
        "mean_share": float(np.mean(s)),
        "rmse_same_effort": rmse(target, fixed),
    }
    if intervention is not None:
        row["interventions"] = count_runs(s > intervention[0], intervention[1])[0]
    return row


def drive_order(frames: FrameSet, split: str) -> list[np.ndarray]:
    """Frame indices of each drive of `split`, in time order."""
    idx = frames.indices(split)
    if not len(idx):
        raise ConfigError(f"replay.split {split!r} has no frames in this data source")
    return [
        d[np.argsort(frames.time_s[d], kind="stable")]
        for d in (idx[frames.drive[idx] == k] for k in np.unique(frames.drive[idx]))
    ]

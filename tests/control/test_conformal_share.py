"""The conformal share rule: hand over where the interval is wider than the tolerance, and an interval that
never knows the label of its own frame or a later one, frame by frame in the closed loop as on a log."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from closed_loop_kit import make_episode

from bayesdrive.conformal.online import ConformalConfig
from bayesdrive.control.blend import ConformalShare
from bayesdrive.control.humans import SimulatedHuman
from bayesdrive.control.intervals import FrameIntervals
from bayesdrive.control.perception import OraclePerception
from bayesdrive.control.recorded import tolerance_rows
from bayesdrive.errors import ConfigError


def calibration(n: int = 200, seed: int = 0) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    var = rng.uniform(1e-5, 4e-5, n)
    target = rng.normal(0.0, 0.02, n)
    return {"target": target, "mean": target + rng.normal(0, np.sqrt(var)), "var": var}


def drive(n: int = 120, seed: int = 1) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Labels, predictions and variances of a drive whose error triples half-way (the tracker must move)."""
    rng = np.random.default_rng(seed)
    var = rng.uniform(1e-5, 4e-5, n)
    scale = np.where(np.arange(n) < n // 2, 1.0, 3.0)
    label = rng.normal(0.0, 0.02, n)
    return label, label + scale * rng.normal(0, np.sqrt(var)), var


def step_through(
    intervals: FrameIntervals, label: np.ndarray, pred: np.ndarray, var: np.ndarray
) -> np.ndarray:
    """The closed loop's order: a frame's half-width before its command, its label after it."""
    intervals.start()
    out = np.empty(len(label))
    for t in range(len(label)):
        out[t] = intervals.half_width(float(var[t]))
        intervals.update(float(label[t]), float(pred[t]))
    return out


def test_the_share_is_one_exactly_where_the_half_width_exceeds_the_tolerance() -> None:
    rule = ConformalShare(tolerance=0.01, level=0.95)
    half_width = np.array([0.0, 0.005, 0.01, np.nextafter(0.01, 1.0), 0.3, math.inf])
    np.testing.assert_array_equal(rule.share(half_width), [0, 0, 0, 1, 1, 1])
    u, s = rule.blend(np.full(6, 0.02), np.full(6, -0.01), half_width)
    np.testing.assert_array_equal(u, np.where(s == 1, -0.01, 0.02))  # one command or the other, never mixed
    assert rule.policy == "shared" and rule.kappa is None
    assert ConformalShare(tolerance=math.inf, level=0.95).policy == "network"
    for tolerance in (0.0, -0.01):
        with pytest.raises(ConfigError, match="^control.tolerance must be > 0"):
            ConformalShare(tolerance=tolerance, level=0.95)


@pytest.mark.parametrize("kind", ["split", "aci", "dtaci", "pid"])
@pytest.mark.parametrize("delay", [0, 3])
def test_frame_by_frame_intervals_are_those_of_run_tracker(kind: str, delay: int) -> None:
    cfg = ConformalConfig(kind=kind, delay=delay, step=0.05, pool_size=150)
    intervals = FrameIntervals(cfg, calibration(), 0.9)
    label, pred, var = drive()
    stepped = step_through(intervals, label, pred, var)
    logged, _ = intervals.sequence(label, pred, var)
    np.testing.assert_array_equal(stepped, logged)
    if kind != "split":
        assert len(np.unique(stepped / np.sqrt(var))) > 1  # the threshold moved along the drive


@pytest.mark.parametrize("delay", [0, 4])
def test_the_interval_of_frame_t_ignores_the_labels_of_frames_t_and_later(delay: int) -> None:
    intervals = FrameIntervals(ConformalConfig(kind="aci", delay=delay, step=0.05), calibration(), 0.9)
    label, pred, var = drive()
    k = 40
    changed = label.copy()
    changed[k:] += 0.5  # every label from frame k on misses by far
    before = step_through(intervals, label, pred, var)
    after = step_through(intervals, changed, pred, var)
    np.testing.assert_array_equal(before[: k + delay + 1], after[: k + delay + 1])
    assert not np.array_equal(before[k + delay + 1 :], after[k + delay + 1 :])


def test_each_half_width_is_answered_by_one_label() -> None:
    intervals = FrameIntervals(ConformalConfig(kind="aci"), calibration(), 0.95)
    with pytest.raises(RuntimeError, match="half_width must precede"):
        intervals.update(0.0, 0.0)
    intervals.half_width(1e-5)
    with pytest.raises(RuntimeError, match="update must follow"):
        intervals.half_width(1e-5)


class SwervingHuman(SimulatedHuman):
    """The expert until step `k`, then a hard swerve: a label the interval must not see early."""

    def __init__(self, k: int) -> None:
        super().__init__(name="swerving")
        self.k = k

    def reset(self, dt: float, seed: int) -> None:
        super().reset(dt, seed)
        self.steps = 0

    def respond(self, ideal: float) -> float:
        self.steps += 1
        return super().respond(ideal) + (0.05 if self.steps > self.k else 0.0)


def test_the_closed_loop_interval_at_step_t_ignores_the_human_from_step_t_on() -> None:
    k, delay, steps = 15, 2, 30
    oracle = OraclePerception(var={"clear": 1e-6})
    cfg = ConformalConfig(kind="aci", delay=delay, step=0.05)
    cal = oracle.calibration(seed=7, dt=0.05)

    def run(human: SimulatedHuman) -> dict[str, np.ndarray]:
        episode = make_episode(perception=oracle, human=human, steps=steps)
        episode = dataclasses.replace(
            episode, rule=ConformalShare(tolerance=0.01, level=0.95), intervals=FrameIntervals(cfg, cal, 0.95)
        )
        trace, _ = episode.run(seed=0)
        return trace

    calm, swerving = run(SimulatedHuman()), run(SwervingHuman(k))
    assert not np.array_equal(calm["u_human"][k:], swerving["u_human"][k:])
    np.testing.assert_array_equal(
        calm["half_width"][: k + delay + 1], swerving["half_width"][: k + delay + 1]
    )
    assert not np.array_equal(calm["half_width"][k + delay + 1 :], swerving["half_width"][k + delay + 1 :])
    np.testing.assert_array_equal(swerving["share"], swerving["half_width"] > 0.01)


def test_the_conformal_rule_needs_its_intervals() -> None:
    episode = make_episode()
    with pytest.raises(ConfigError, match="^control.share=conformal needs conformal intervals"):
        dataclasses.replace(episode, rule=ConformalShare(tolerance=0.01, level=0.95))


def test_tolerance_rows_hand_over_more_as_the_tolerance_falls() -> None:
    rng = np.random.default_rng(2)
    target = rng.normal(0, 0.02, 400)
    human = target + rng.normal(0, 0.002, 400)
    half_width = rng.uniform(0.0, 0.03, 400)
    mean = target + rng.normal(0, 1.0, 400) * half_width / 2
    tolerances = [0.05, 0.02, 0.01, 0.005]
    rows = tolerance_rows(target, mean, half_width, human, tolerances, level=0.95, intervention=(0.5, 2))
    assert [r["tolerance"] for r in rows] == tolerances and {r["share"] for r in rows} == {"conformal"}
    shares = [r["mean_share"] for r in rows]
    assert shares == sorted(shares) and shares[0] == 0.0 and 0.5 < shares[-1] < 1.0
    for row, tolerance in zip(rows, tolerances, strict=True):
        s = half_width > tolerance
        assert row["mean_share"] == pytest.approx(s.mean())
        assert row["rmse"] == pytest.approx(np.sqrt(np.mean((np.where(s, human, mean) - target) ** 2)))
        assert set(row) >= {"rmse", "mae", "mean_share", "rmse_same_effort", "interventions", "kappa"}
    assert rows[-1]["rmse"] < rows[0]["rmse"]  # the wide intervals were the frames with the large errors


def test_the_oracle_calibrates_on_draws_of_its_own_error() -> None:
    oracle = OraclePerception(var={"clear": 4e-6, "night": 4e-4})
    cal = oracle.calibration(seed=3, dt=0.05)
    assert len(cal["target"]) == 1000 and np.all(cal["var"] == 4e-6)
    z = (cal["mean"] - cal["target"]) / np.sqrt(cal["var"])
    assert abs(np.std(z) - 1.0) < 0.1  # its own standard normal error, drawn independently
    assert abs(np.corrcoef(z[1:], z[:-1])[0, 1]) < 0.1
    np.testing.assert_array_equal(cal["mean"], oracle.calibration(seed=3, dt=0.05)["mean"])
    assert not np.array_equal(cal["mean"], oracle.calibration(seed=4, dt=0.05)["mean"])

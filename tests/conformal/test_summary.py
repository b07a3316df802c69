"""One split's conformal intervals (bayesdrive.conformal.summary): coverage under exchangeability and under
a shift, no look-ahead, the window and recovery numbers, time order, and the one-line refusals."""

from __future__ import annotations

import numpy as np
import pytest

from bayesdrive.conformal.online import ConformalConfig, conformal_quantile
from bayesdrive.conformal.summary import (
    check_time_order,
    check_window,
    conformal_sequence,
    conformal_split,
    recovery_frames,
    time_order,
    window_coverage,
)
from bayesdrive.errors import ConfigError, DataError
from test_config import _app

KIND_STEPS = {"split": 0.05, "aci": 0.01, "dtaci": 0.05, "pid": 0.1}  # aci, pid: conf/conformal's steps


def _sequence(
    frames: int, seed: int, noise: np.ndarray | float = 1.0, hz: float = 10.0
) -> dict[str, np.ndarray]:
    """One drive at `hz`: targets N(0, noise^2) around a zero mean, the predicted variance 1 throughout."""
    rng = np.random.default_rng(seed)
    return {
        "target": rng.normal(size=frames) * noise,
        "mean": np.zeros(frames),
        "var": np.ones(frames),
        "drive": np.full(frames, "d0"),
        "time_s": np.arange(frames) / hz,
    }


def _doubling(frames: int = 4000, seed: int = 1) -> dict[str, np.ndarray]:
    """The noise doubles half-way along the drive; the predicted variance does not see it."""
    return _sequence(frames, seed, np.where(np.arange(frames) < frames // 2, 1.0, 2.0))


def _calibration(frames: int = 1000, seed: int = 2) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    return {"target": rng.normal(size=frames), "mean": np.zeros(frames), "var": np.ones(frames)}


def _run(kind: str, seq: dict, calibration: dict, **kwargs) -> tuple[dict[str, np.ndarray], dict]:
    cfg = ConformalConfig(kind=kind, step=KIND_STEPS[kind], levels=[0.95], **kwargs)
    return conformal_sequence(cfg, seq, calibration)


def test_split_covers_an_exchangeable_sequence() -> None:
    frames, pool = 4000, 1000
    arrays, summary = _run("split", _sequence(frames, 7), _calibration(pool, 8))
    # the pool's own draw and the sequence's both spread the coverage: four of their standard deviations
    tolerance = 4 * np.sqrt(0.95 * 0.05 * (1 / frames + 1 / pool))
    assert abs(summary["coverage_95"] - 0.95) <= tolerance
    assert summary["coverage_95"] == summary["split_coverage_95"]
    q = conformal_quantile(np.sort(np.abs(_calibration(pool, 8)["target"])), 0.05)
    np.testing.assert_array_equal(arrays["conformal_half_width_95"], np.full(frames, q))


@pytest.mark.parametrize("kind", ["aci", "pid"])
def test_adaptive_trackers_recover_coverage_when_the_noise_doubles(kind: str) -> None:
    _, summary = _run(kind, _doubling(), _calibration())
    _, split = _run("split", _doubling(), _calibration())
    assert 0.94 <= summary["coverage_95"] <= 0.96
    assert split["coverage_95"] < 0.9  # the static interval keeps the first half's width
    assert summary["split_coverage_95"] == split["coverage_95"]
    assert summary["window_min_95"] > split["window_min_95"]
    assert summary["width_vs_split_95"] > 1.0  # it covers by widening


def test_dtaci_recovers_coverage_when_the_noise_doubles() -> None:
    _, summary = _run("dtaci", _doubling(), _calibration())
    assert 0.93 <= summary["coverage_95"] <= 0.97
    assert summary["window_min_95"] > summary["split_window_min_95"]


@pytest.mark.parametrize("delay", [0, 3])
@pytest.mark.parametrize("kind", ["split", "aci", "dtaci", "pid"])
def test_a_frame_never_sees_a_later_label(kind: str, delay: int) -> None:
    """Labels of frames >= t0 rewritten: frames < t0 keep their hits, frames <= t0 + delay their interval."""
    t0, calibration = 150, _calibration(200, 4)
    seq = _sequence(300, 3)
    changed = dict(seq, target=seq["target"].copy())
    changed["target"][t0:] = np.random.default_rng(9).normal(size=300 - t0) * 5.0
    before, _ = _run(kind, seq, calibration, delay=delay, window_s=1.0, pool_size=200)
    after, _ = _run(kind, changed, calibration, delay=delay, window_s=1.0, pool_size=200)
    width, held = "conformal_half_width_95", "conformal_held_95"
    np.testing.assert_array_equal(after[width][: t0 + delay + 1], before[width][: t0 + delay + 1])
    np.testing.assert_array_equal(after[held][:t0], before[held][:t0])
    assert not np.array_equal(after[held], before[held])  # the rewrite did reach the later frames


@pytest.mark.parametrize("kind", ["aci", "dtaci", "pid"])
def test_a_label_arrives_exactly_delay_frames_late(kind: str) -> None:
    """Frame t0 turned from a hit into a miss moves the threshold of frame t0 + 1 + delay, not earlier."""
    t0, calibration = 150, _calibration(200, 4)
    seq = _sequence(300, 3)
    width = "conformal_half_width_95"
    for delay in (0, 3):
        before, _ = _run(kind, seq, calibration, delay=delay, window_s=1.0, pool_size=200)
        assert before["conformal_held_95"][t0]
        changed = dict(seq, target=seq["target"].copy())
        changed["target"][t0] = 50.0
        after, _ = _run(kind, changed, calibration, delay=delay, window_s=1.0, pool_size=200)
        assert not after["conformal_held_95"][t0]
        np.testing.assert_array_equal(after[width][: t0 + delay + 1], before[width][: t0 + delay + 1])
        assert after[width][t0 + delay + 1] != before[width][t0 + delay + 1]


def test_window_coverage_by_hand() -> None:
    """1 Hz, a 3 s window: the window ending at t holds t - 2, t - 1, t, and is complete from t = 3 s of
    its drive on; the second drive's windows start afresh."""
    held = np.array([1, 0, 1, 1, 0, 0, 1, 1, 1, 0] + [1, 1, 0, 0, 0, 1], dtype=float)
    drive = np.array(["a"] * 10 + ["b"] * 6)
    time_s = np.r_[np.arange(10.0), np.arange(6.0)]
    nan = np.nan
    expected = [nan, nan, nan, 2 / 3, 2 / 3, 1 / 3, 1 / 3, 2 / 3, 1.0, 2 / 3] + [
        nan,
        nan,
        nan,
        1 / 3,
        0.0,
        1 / 3,
    ]
    np.testing.assert_allclose(window_coverage(held, drive, time_s, 3.0), expected, rtol=0, atol=1e-15)


def test_a_pause_longer_than_the_window_starts_a_new_stretch() -> None:
    """Blocks of a blocked split, 60 s apart in one drive: the window after the pause holds no frame of the
    block before it, and is complete only once its own block has run the window's length."""
    held = np.array([0, 0, 0, 0, 1, 1, 1, 1, 1], dtype=float)
    drive = np.array(["a"] * 9)
    time_s = np.r_[np.arange(4.0), 64.0 + np.arange(5.0)]
    nan = np.nan
    expected = [nan, nan, nan, 0.0, nan, nan, nan, 1.0, 1.0]
    np.testing.assert_allclose(window_coverage(held, drive, time_s, 3.0), expected, rtol=0, atol=1e-15)
    with pytest.raises(ConfigError, match=r"longest stretch of the split \(4\.00 s\)"):
        check_window(5.0, drive, time_s)
    check_window(4.0, drive, time_s)  # the second block is 4 s long: a window fits


def test_recovery_frames_counts_from_the_worst_window() -> None:
    rolling = np.array([np.nan, np.nan, 0.9, 0.5, 0.7, 0.96, 0.8, 0.4, 0.93, 0.95])
    assert recovery_frames(rolling, 0.95) == 2  # worst 0.4 at index 7, 0.95 again at index 9
    assert recovery_frames(rolling[:9], 0.95) is None  # never covers again after its worst
    assert recovery_frames(np.array([0.97, 0.96, 0.99]), 0.95) == 0  # the worst already covers
    assert recovery_frames(np.full(4, np.nan), 0.95) is None


def test_time_order_refuses_a_frame_without_a_time_naming_it() -> None:
    with pytest.raises(DataError, match=r"^frame 2 \(drive b\) has no time stamp"):
        time_order(np.array(["a", "a", "b"]), np.array([0.0, 0.1, np.nan]))
    np.testing.assert_array_equal(time_order(np.array(["b", "a", "a"]), np.array([0.0, 0.2, 0.1])), [2, 1, 0])


def test_check_time_order_names_the_frame_that_runs_backwards_or_resumes() -> None:
    with pytest.raises(
        DataError, match=r"^frames are not in time order: frame 2 \(drive a, t=0\.05 s\) follows"
    ):
        check_time_order(np.array(["a", "a", "a"]), np.array([0.0, 0.1, 0.05]))
    with pytest.raises(
        DataError, match=r"^frames are not in time order: drive a resumes after another drive"
    ):
        check_time_order(np.array(["a", "a", "b", "a"]), np.array([0.0, 0.1, 0.0, 0.2]))
    check_time_order(np.array(["a", "a", "b"]), np.array([0.0, 0.1, 0.0]))  # in order: no refusal


@pytest.mark.parametrize("kind", ["split", "aci", "dtaci", "pid"])
def test_split_of_shuffled_frames_is_the_ordered_sequence_unpermuted(kind: str) -> None:
    first, second = _sequence(200, 5), _sequence(150, 6)
    ordered = {k: np.r_[first[k], second[k]] for k in first}
    ordered["drive"] = np.r_[first["drive"], np.full(150, "d1")]
    perm = np.random.default_rng(0).permutation(350)
    shuffled = {k: v[perm] for k, v in ordered.items()}
    cfg = ConformalConfig(kind=kind, step=KIND_STEPS[kind], window_s=2.0)
    calibration = _calibration(300, 7)
    expected, expected_summary = conformal_sequence(cfg, ordered, calibration)
    got, summary = conformal_split(cfg, shuffled, calibration)
    assert summary == expected_summary
    assert set(got) == {f"conformal_{a}_{k}" for a in ("half_width", "held") for k in ("68", "95")}
    for key, values in got.items():
        np.testing.assert_array_equal(values, expected[key][perm])


def test_split_refuses_a_frame_without_a_time_naming_it() -> None:
    seq = _sequence(50, 1)
    seq["time_s"][17] = np.nan
    with pytest.raises(DataError, match=r"^frame 17 \(drive d0\) has no time stamp"):
        conformal_split(ConformalConfig(kind="aci", window_s=1.0), seq, _calibration(50))


def test_sequence_refuses_a_window_longer_than_its_longest_stretch() -> None:
    seq = _sequence(100, 1)  # 9.9 s at 10 Hz
    with pytest.raises(ConfigError, match=r"^conformal\.window_s=10 is longer than the longest stretch"):
        conformal_sequence(ConformalConfig(kind="split", window_s=10.0), seq, _calibration(50))


def test_sequence_refuses_an_empty_calibration() -> None:
    empty = {"target": np.zeros(0), "mean": np.zeros(0), "var": np.zeros(0)}
    with pytest.raises(ConfigError, match=r"^conformal\.kind=aci needs validation frames to calibrate on"):
        conformal_sequence(ConformalConfig(kind="aci", window_s=1.0), _sequence(50, 1), empty)


def test_score_auto_normalizes_where_every_variance_is_positive() -> None:
    seq, calibration = _sequence(200, 2), _calibration(100, 3)
    seq["var"] = np.linspace(0.25, 4.0, 200)
    cfg = ConformalConfig(kind="split", levels=[0.9], window_s=1.0)
    arrays, summary = conformal_sequence(cfg, seq, calibration)
    assert summary["score"] == "normalized"
    q = conformal_quantile(np.sort(np.abs(calibration["target"])), 0.1)  # calibration sigma is 1
    np.testing.assert_allclose(arrays["conformal_half_width_90"], q * np.sqrt(seq["var"]), rtol=1e-15)
    np.testing.assert_array_equal(
        arrays["conformal_held_90"], np.abs(seq["target"]) <= q * np.sqrt(seq["var"])
    )


@pytest.mark.parametrize("where", ["sequence", "calibration"])
def test_score_auto_is_the_residual_where_a_variance_is_zero(where: str) -> None:
    """dropout=none without a noise term: no sigma to divide by, so the score is |y - mu|."""
    seq, calibration = _sequence(200, 2), _calibration(100, 3)
    seq["var"] = np.linspace(0.25, 4.0, 200)
    calibration["var"] = np.linspace(0.5, 2.0, 100)
    (seq if where == "sequence" else calibration)["var"][:] = 0.0
    arrays, summary = conformal_sequence(
        ConformalConfig(kind="split", levels=[0.9], window_s=1.0), seq, calibration
    )
    assert summary["score"] == "residual"
    q = conformal_quantile(np.sort(np.abs(calibration["target"])), 0.1)
    np.testing.assert_array_equal(arrays["conformal_half_width_90"], np.full(200, q))


def test_score_normalized_refuses_a_zero_variance() -> None:
    seq = _sequence(50, 1)
    seq["var"][3] = 0.0
    with pytest.raises(DataError, match=r"^conformal\.score=normalized needs a positive variance"):
        conformal_sequence(
            ConformalConfig(kind="split", score="normalized", window_s=1.0), seq, _calibration(50)
        )


@pytest.mark.slow
@pytest.mark.parametrize(
    ("override", "line"),
    [
        ("conformal.step=0", "error: conformal.step must be > 0, got 0.0"),
        (
            "conformal.levels=[0.5,1.2]",
            "error: conformal.levels must be a list of levels in (0, 1), got [0.5, 1.2]",
        ),
    ],
)
def test_train_refuses_a_bad_conformal_value_in_one_line(override: str, line: str, tmp_path) -> None:
    proc = _app("train.py", "conformal=aci", override, "debug=fast", f"hydra.run.dir={tmp_path}")
    assert proc.returncode != 0
    assert proc.stderr.strip().splitlines() == [line]

import numpy as np
import pytest

from bayesdrive.control.metrics import by_condition, count_runs, episode_metrics


def test_count_runs_counts_runs_longer_than_n():
    mask = np.array([0, 1, 1, 0, 1, 1, 1, 1, 0, 1], dtype=bool)
    assert count_runs(mask)[0] == 3
    n, starts = count_runs(mask, longer_than=2)
    assert n == 1 and starts.tolist() == [4]


def _trace(e, share):
    n = len(e)
    return {
        "e": np.asarray(e, float),
        "share": np.asarray(share, float),
        "end_s": np.asarray(1000.0),
        "mean": np.zeros(n),
        "k_road": np.zeros(n),
        "var": np.full(n, 1e-4),
        "condition": np.array(["clear"] * (n // 2) + ["night"] * (n - n // 2)),
    }


def test_departures_interventions_and_autonomy():
    hz = 20.0
    e = np.zeros(1200)
    e[100:130] = 1.5  # departure 1 at t = 5 s
    e[400:410] = -2.0  # departure 2
    share = np.zeros(1200)
    share[600:700] = 0.9  # 100 steps > 10: one intervention
    share[800:805] = 0.9  # too short
    m = episode_metrics(
        _trace(e, share), hz, departure_m=1.0, intervention_threshold=0.5, intervention_steps=10
    )
    assert m["departures"] == 2 and m["departures_per_km"] == pytest.approx(2.0)
    assert m["time_to_first_departure_s"] == pytest.approx(5.0)
    assert m["interventions"] == 1 and m["interventions_per_km"] == pytest.approx(1.0)
    assert m["autonomy"] == pytest.approx(1.0 - 6.0 / 60.0)
    assert m["mean_share"] == pytest.approx(105 * 0.9 / 1200)
    assert m["mean_abs_offset_m"] == pytest.approx((30 * 1.5 + 10 * 2.0) / 1200)


def test_no_departure_gives_null_time_and_by_condition_splits():
    trace = _trace(np.full(100, 0.2), np.r_[np.zeros(50), np.ones(50)])
    m = episode_metrics(trace, 20.0, 1.0, 0.5, 10)
    assert m["departures"] == 0 and m["time_to_first_departure_s"] is None
    rows = by_condition(trace)
    assert rows["clear"]["mean_share"] == 0.0 and rows["night"]["mean_share"] == 1.0

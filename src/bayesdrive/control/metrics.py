"""Per-episode metrics of a closed-loop drive: lane keeping, human effort, PilotNet autonomy.

- lane departure: an entry into |e| > departure_m (a new one only after coming back inside);
- intervention: a run of more than `intervention_steps` consecutive steps with s > threshold;
- autonomy (PilotNet, Bojarski et al. 2016): 1 - interventions * 6 s / elapsed time, floored at 0.
"""

from __future__ import annotations

import numpy as np

from bayesdrive.metrics.uncertainty import rmse

INTERVENTION_PENALTY_S = 6.0


def count_runs(mask: np.ndarray, longer_than: int = 0) -> tuple[int, np.ndarray]:
    """Number of runs of True longer than `longer_than` steps, and the start index of each."""
    m = np.concatenate([[False], np.asarray(mask, dtype=bool), [False]])
    starts = np.flatnonzero(~m[:-1] & m[1:])
    ends = np.flatnonzero(m[:-1] & ~m[1:])
    keep = (ends - starts) > longer_than
    return int(keep.sum()), starts[keep]


def episode_metrics(
    trace: dict[str, np.ndarray],
    hz: float,
    departure_m: float,
    intervention_threshold: float,
    intervention_steps: int,
) -> dict[str, float | int | None]:
    e, share = trace["e"], trace["share"]
    steps = len(e)
    elapsed = steps / hz
    km = max(float(trace["end_s"]), 1e-9) / 1000.0
    departures, departure_starts = count_runs(np.abs(e) > departure_m)
    interventions, _ = count_runs(share > intervention_threshold, intervention_steps)
    return {
        "steps": steps,
        "elapsed_s": round(elapsed, 3),
        "distance_km": round(km, 5),
        "mean_abs_offset_m": float(np.mean(np.abs(e))) if steps else None,
        "max_abs_offset_m": float(np.max(np.abs(e))) if steps else None,
        "departures": departures,
        "departures_per_km": departures / km,
        "time_to_first_departure_s": float(departure_starts[0] / hz) if departures else None,
        "mean_share": float(np.mean(share)) if steps else None,
        "interventions": interventions,
        "interventions_per_km": interventions / km,
        "autonomy": max(0.0, 1.0 - interventions * INTERVENTION_PENALTY_S / elapsed) if steps else None,
        "perception_rmse": rmse(trace["k_road"], trace["mean"]) if steps else None,
        "mean_var": float(np.mean(trace["var"])) if steps else None,
    }


def by_condition(trace: dict[str, np.ndarray]) -> dict[str, dict[str, float]]:
    """Mean share, variance and |offset| per condition: the hand-over in numbers."""
    out = {}
    for name in dict.fromkeys(trace["condition"].tolist()):
        m = trace["condition"] == name
        out[name] = {
            "steps": int(m.sum()),
            "mean_share": float(trace["share"][m].mean()),
            "mean_var": float(trace["var"][m].mean()),
            "mean_abs_offset_m": float(np.abs(trace["e"][m]).mean()),
        }
    return out

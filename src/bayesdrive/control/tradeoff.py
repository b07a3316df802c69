"""The kappa trade-off of a `drive.py -m` sweep: safety against human effort, beside both baselines.

`TradeoffCallback` runs when a multirun ends (it is set in conf/drive.yaml) and writes `tradeoff.json`
and `tradeoff.png` into the sweep folder; `python -m bayesdrive.control.tradeoff <sweep dir>` redraws
them. Jobs of one (policy, kappa, share, uncertainty) are averaged over their seeds. kappa=0 is the
network-only and kappa=inf the human-only baseline.
"""

from __future__ import annotations

import math
import sys
from collections import defaultdict
from pathlib import Path
from typing import Any

from hydra.experimental.callback import Callback
from omegaconf import DictConfig

from bayesdrive.control.plots import tradeoff_plot
from bayesdrive.records import atomic_write_json, read_record

AVERAGED = (
    "mean_abs_offset_m",
    "departures_per_km",
    "mean_share",
    "interventions_per_km",
    "autonomy",
    "perception_rmse",
)


def collect(sweep_dir: str | Path) -> list[dict[str, Any]]:
    """One row per (policy, kappa, share rule, variance read): metrics averaged over the seeds of the
    sweep's episode jobs; the baselines ignore the rule, so their seeds pool across it."""
    groups: dict[tuple, list[dict[str, Any]]] = defaultdict(list)
    for path in sorted(Path(sweep_dir).glob("*/metrics.json")):
        record = read_record(path)
        if record.get("task") != "episode":
            continue
        kappa = math.inf if record["policy"] == "human" else float(record["kappa"])
        rule = (
            (record["share"], record.get("uncertainty", "total"))
            if record["policy"] == "shared"
            else ("", "")
        )
        groups[(record["policy"], kappa, *rule)].append(record)
    rows = []
    for (policy, kappa, share, part), records in sorted(
        groups.items(), key=lambda g: (g[0][1], g[0][0], g[0][3])
    ):
        row: dict[str, Any] = {"policy": policy, "kappa": kappa, "share": share, "uncertainty": part}
        row["seeds"] = len({r["seed"] for r in records})
        for key in AVERAGED:
            values = [r["episode"][key] for r in records if r["episode"].get(key) is not None]
            row[key] = sum(values) / len(values) if values else None
        first = [r["episode"]["time_to_first_departure_s"] for r in records]
        row["episodes_with_departure"] = sum(v is not None for v in first)
        rows.append(row)
    return rows


def write_tradeoff(sweep_dir: str | Path) -> list[dict[str, Any]]:
    rows = collect(sweep_dir)
    if rows:
        atomic_write_json(Path(sweep_dir) / "tradeoff.json", {"rows": rows})
        tradeoff_plot(Path(sweep_dir) / "tradeoff.png", rows)
    return rows


class TradeoffCallback(Callback):
    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        rows = write_tradeoff(config.hydra.sweep.dir)
        for r in rows:
            print(
                f"{r['policy']:7s} kappa={r['kappa']:<6g} {r['uncertainty'] or '-':10s} "
                f"mean s {r['mean_share']:.3f}  "
                f"departures/km {r['departures_per_km']:.2f}  mean |e| {r['mean_abs_offset_m']:.3f} m  "
                f"autonomy {r['autonomy']:.3f}  ({r['seeds']} seeds)"
            )


if __name__ == "__main__":
    if len(sys.argv) != 2 or not Path(sys.argv[1]).is_dir():
        sys.exit("usage: python -m bayesdrive.control.tradeoff <sweep dir>")
    if not write_tradeoff(sys.argv[1]):
        sys.exit(f"error: no episode metrics.json under {sys.argv[1]}/*/")

"""The kappa trade-off of a `drive.py -m` sweep: safety against human effort, beside both baselines.

`TradeoffCallback` runs when a multirun ends (it is set in conf/drive.yaml) and writes `tradeoff.json`
and `tradeoff.png` into the sweep folder; `python -m bayesdrive.control.tradeoff <sweep dir>` redraws
them. Jobs of one rule (policy, kappa, share, uncertainty; for `control.share=conformal`: tolerance,
level and tracker instead of kappa; for `control.share=novelty`: delta and score; `either`: all of them)
are averaged over their seeds. kappa=0 is the network-only and kappa=inf the human-only baseline.
"""

from __future__ import annotations

import math
import sys
from collections import defaultdict
from pathlib import Path
from typing import Any

from hydra.experimental.callback import Callback
from omegaconf import DictConfig

from bayesdrive.control.blend import THRESHOLD_RULES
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


RULE_KEYS = ("share", "uncertainty", "tolerance", "level", "tracker", "delta", "score")  # names a shared rule


def _rule(record: dict[str, Any]) -> tuple:
    """The record's RULE_KEYS; the baselines read no rule, so theirs are empty and their seeds pool."""
    if record["policy"] != "shared":
        return ("", "", None, None, None, None, None)
    either = record["share"] == "either"
    conformal, novelty = either or record["share"] == "conformal", either or record["share"] == "novelty"
    tracker = (record.get("conformal") or {}).get("kind") if conformal else None
    return (
        record["share"],
        record.get("uncertainty", "total"),
        record.get("tolerance") if conformal else None,
        record.get("level") if conformal else None,
        tracker,
        record.get("delta") if novelty else None,
        record.get("score") if novelty else None,
    )


def _order(key: tuple) -> tuple:
    """Variance rules and baselines by kappa, as before; conformal rules after them, by falling
    tolerance (rising share); novelty rules last, by rising delta (rising share)."""
    policy, kappa, share, part, tolerance, level, tracker, delta, score = key
    if share == "conformal":
        return (1, 0.0, policy, part, tracker or "", level or 0.0, -(tolerance or 0.0))
    if share == "novelty":
        return (2, 0.0, policy, part, score or "", 0.0, delta or 0.0)
    if share == "either":
        return (3, delta or 0.0, policy, part, f"{tracker}{score}", level or 0.0, -(tolerance or 0.0))
    return (0, kappa, policy, part, "", 0.0, 0.0)


def collect(sweep_dir: str | Path) -> list[dict[str, Any]]:
    """One row per (policy, kappa, share rule, variance read; a conformal rule's tolerance, level and
    tracker): metrics averaged over the seeds of the sweep's episode jobs; the baselines ignore the rule,
    so their seeds pool across it."""
    groups: dict[tuple, list[dict[str, Any]]] = defaultdict(list)
    for path in sorted(Path(sweep_dir).glob("*/metrics.json")):
        record = read_record(path)
        if record.get("task") != "episode":
            continue
        policy = record["policy"]
        kappa = math.inf if policy == "human" else 0.0 if policy == "network" else record["kappa"]
        rule = _rule(record)
        threshold = rule[0] in THRESHOLD_RULES
        groups[(policy, None if threshold else float(kappa), *rule)].append(record)
    rows = []
    for key, records in sorted(groups.items(), key=lambda g: _order(g[0])):
        row: dict[str, Any] = {"policy": key[0], "kappa": key[1]} | dict(zip(RULE_KEYS, key[2:], strict=True))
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
            rule = (
                f"tol={r['tolerance']:<8g}"
                if r["share"] == "conformal"
                else f"delta={r['delta']:<6g}"
                if r["share"] == "novelty"
                else f"delta={r['delta']:g} tol={r['tolerance']:g}"
                if r["share"] == "either"
                else f"kappa={r['kappa']:<6g}"
            )
            print(
                f"{r['policy']:7s} {rule} {r['uncertainty'] or '-':10s} "
                f"mean s {r['mean_share']:.3f}  "
                f"departures/km {r['departures_per_km']:.2f}  mean |e| {r['mean_abs_offset_m']:.3f} m  "
                f"autonomy {r['autonomy']:.3f}  ({r['seeds']} seeds)"
            )


if __name__ == "__main__":
    if len(sys.argv) != 2 or not Path(sys.argv[1]).is_dir():
        sys.exit("usage: python -m bayesdrive.control.tradeoff <sweep dir>")
    if not write_tradeoff(sys.argv[1]):
        sys.exit(f"error: no episode metrics.json under {sys.argv[1]}/*/")

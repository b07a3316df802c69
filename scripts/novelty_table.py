"""The novelty measurements of docs/NOVELTY.md: OOD AUROC and false alarms per score, over seeds.

Reads every evaluation.json (evaluate.py) under each folder, or where a folder holds none the training
jobs' metrics.json (`ood`, `novelty.test`), and prints one Markdown row per folder and score: mean,
sample std and the 95% bootstrap CI over the checkpoints (seeds are the unit) of the AUROC against the
frames of held-out conditions (own data) or of other logs (`data=`), of the fraction of familiar test
frames with p <= delta (own data), of all frames flagged, and of the badly predicted frames (|error| >
the validation 95th percentile) flagged.

    python scripts/novelty_table.py outputs/sweeps/novelty-world-night both=outputs/sweeps/a,outputs/sweeps/b

An argument `LABEL=F1,F2` pools the checkpoints of several folders into one row labelled LABEL.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from bayesdrive.analysis.jobs import load_evaluations
from bayesdrive.analysis.stats import describe
from bayesdrive.metrics.registry import FEATURE_SCORES
from bayesdrive.records import read_record

SCORES = ("var", "var_two_sided", *FEATURE_SCORES)


def cell(values: list[float], digits: int = 3) -> str:
    values = [v for v in values if v is not None and not math.isnan(v)]
    if not values:
        return "-"
    d = describe(values)
    spread = (
        "" if d["n"] < 2 else f" ± {d['std']:.{digits}f} [{d['ci_lo']:.{digits}f}, {d['ci_hi']:.{digits}f}]"
    )
    return f"{d['mean']:.{digits}f}{spread}"


def results_of(folder: str) -> list[dict]:
    """Per checkpoint {ood, novelty: {alarms}}: evaluate.py's records, else the training jobs' own."""
    evaluated = load_evaluations([folder])
    if evaluated:
        return evaluated
    records = [read_record(p) for p in sorted(Path(folder).glob("*/metrics.json"))]
    return [
        {"ood": r.get("ood"), "novelty": {"alarms": (r.get("novelty") or {}).get("test")}}
        for r in records
        if r.get("status") == "completed"
    ]


def rows(arg: str) -> list[str]:
    label, _, folders = arg.rpartition("=")
    results = [r for folder in folders.split(",") for r in results_of(folder)]
    label = label or folders.rstrip("/").rsplit("/", 1)[-1]
    out = []
    for score in SCORES:
        auroc = [(r.get("ood") or {}).get(f"auroc_{score}") for r in results]
        alarms = [((r.get("novelty") or {}).get("alarms") or {}) for r in results]
        out.append(
            f"| {label} | {score} | {len(results)} | {cell(auroc)} | "
            f"{cell([a.get(f'false_alarm_{score}') for a in alarms])} | "
            f"{cell([a.get(f'flagged_{score}') for a in alarms])} | "
            f"{cell([a.get(f'flags_bad_{score}') for a in alarms])} |"
        )
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folders", nargs="+")
    args = parser.parse_args()
    print("| data | score | n | OOD AUROC | false alarm (p <= 0.05) | flagged | bad frames flagged |")
    print("|---|---|---|---|---|---|---|")
    for arg in args.folders:
        print("\n".join(rows(arg)))


if __name__ == "__main__":
    main()

"""The corruption benchmark's table (docs/DATA.md, "Corruptions"): per corruption and severity, over seeds.

Reads every evaluation.json (evaluate.py, e.g. the `corruptions` sweep) under the folders and pairs each
corrupted evaluation of a checkpoint with its clean one (same checkpoint, split and data; the sweep's
`none` jobs), frame by frame on their `index`. Per corruption and severity: each novelty score's AUROC
(every `novelty_<score>` column, and the variance `var`) of the corrupted frames against the same frames
clean, the fraction of corrupted frames flagged at novelty.delta (every `novelty_p_<score>` column, p <=
delta) beside the clean frames' fraction, and the network's RMSE on them clean and corrupted; each as
mean +- sample std and the 95% bootstrap CI of the mean over the checkpoints (seeds are the unit).

    python scripts/corruption_table.py outputs/evaluations/corruptions [MORE_DIRS...] [--out DIR]

Prints the Markdown table and writes corruption_table.md and corruption_table.csv (one row per corruption,
severity and metric: n, mean, std, ci_lo, ci_hi) to --out (default: the first folder).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from bayesdrive.analysis.jobs import load_evaluations
from bayesdrive.analysis.stats import describe
from bayesdrive.errors import InputError
from bayesdrive.metrics.conditions import NOVELTY_PREFIX, auroc
from bayesdrive.metrics.uncertainty import rmse
from bayesdrive.records import atomic_write, write_csv

P_PREFIX = NOVELTY_PREFIX + "p_"


def predictions(entry: dict[str, Any]) -> dict[str, np.ndarray]:
    """The per-frame columns an evaluation wrote for this checkpoint (predictions/<k>.npz)."""
    if not entry.get("predictions"):
        raise InputError(f"{entry['source']}: {entry['checkpoint']} has no per-frame predictions")
    with np.load(Path(entry["source"]).parent / entry["predictions"]) as f:
        return {k: f[k] for k in f.files}


def delta_of(entry: dict[str, Any]) -> float:
    """The level a frame is flagged at: the scorer's novelty.delta, as the evaluation read it."""
    alarms = (entry.get("novelty") or {}).get("alarms") or {}
    if "delta" in alarms:
        return float(alarms["delta"])
    settings = json.loads(Path(entry["source"]).read_text())["settings"]
    return float(settings["novelty"]["delta"])


def paired(clean: dict[str, np.ndarray], bad: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Rows of `clean` and of `bad` that hold the same frames (their `index`), in one order."""
    common, i, j = np.intersect1d(clean["index"], bad["index"], return_indices=True)
    if not len(common):
        raise InputError("a corrupted evaluation shares no frame index with its clean one")
    return i, j


def pair_metrics(clean: dict[str, np.ndarray], bad: dict[str, np.ndarray], delta: float) -> dict[str, float]:
    """AUROC, flagged fractions and RMSE of one checkpoint's corrupted frames against the same clean."""
    i, j = paired(clean, bad)
    out: dict[str, float] = {}
    scores = [k for k in bad if k.startswith(NOVELTY_PREFIX) and not k.startswith(P_PREFIX)]
    positive = np.repeat([False, True], [len(i), len(j)])
    for key in ["var", *sorted(scores)]:
        if key in clean:
            name = key.removeprefix(NOVELTY_PREFIX)
            value = auroc(np.concatenate([clean[key][i], bad[key][j]]), positive)
            out[f"auroc_{name}"] = math.nan if value is None else value
    for key in sorted(k for k in bad if k.startswith(P_PREFIX)):
        name = key.removeprefix(P_PREFIX)
        out[f"flagged_{name}"] = float(np.mean(bad[key][j] <= delta))
        if key in clean:
            out[f"flagged_clean_{name}"] = float(np.mean(clean[key][i] <= delta))
    out["rmse_clean"] = rmse(clean["target"][i], clean["mean"][i])
    out["rmse_corrupted"] = rmse(bad["target"][j], bad["mean"][j])
    return out


def frames_key(entry: dict[str, Any]) -> str:
    return json.dumps([entry["checkpoint"], entry["split"], entry.get("data")], sort_keys=True)


def table(folders: Sequence[str]) -> dict[tuple[str, int], dict[str, list[float]]]:
    """(corruption, severity) -> metric -> one value per checkpoint."""
    entries = load_evaluations(folders)
    clean = {frames_key(e): e for e in entries if not e.get("corruption")}
    rows: dict[tuple[str, int], dict[str, list[float]]] = {}
    for entry in (e for e in entries if e.get("corruption")):
        c = entry["corruption"]
        if c.get("start_s") is not None or c.get("end_s") is not None:
            raise InputError(f"{entry['source']}: corruption over a window; the table reads whole splits")
        ref = clean.get(frames_key(entry))
        if ref is None:
            raise InputError(
                f"{entry['source']}: no clean evaluation of {entry['checkpoint']} on split {entry['split']} "
                "under the folders (the corruptions sweep's `none` jobs)"
            )
        metrics = pair_metrics(predictions(ref), predictions(entry), delta_of(entry))
        cell = rows.setdefault((c["name"], int(c["severity"])), {})
        for key, value in metrics.items():
            cell.setdefault(key, []).append(value)
    if not rows:
        raise InputError(f"no corrupted evaluation under {', '.join(folders)}")
    return rows


def text(values: list[float]) -> str:
    d = describe(values)
    if not d["n"]:
        return "-"
    spread = "" if d["n"] < 2 else f" ± {d['std']:.3f} [{d['ci_lo']:.3f}, {d['ci_hi']:.3f}]"
    return f"{d['mean']:.3f}{spread}"


def write(rows: dict[tuple[str, int], dict[str, list[float]]], out: Path) -> str:
    """The Markdown table (returned and written) and the long CSV, in `out`."""
    metrics = list(dict.fromkeys(k for cell in rows.values() for k in cell))
    lines = [
        "| corruption | severity | n | " + " | ".join(metrics) + " |",
        "| --- | --- | --- |" + " --- |" * len(metrics),
    ]
    csv_rows = []
    for (name, severity), cell in sorted(rows.items()):
        n = max(len(v) for v in cell.values())
        lines.append(
            f"| {name} | {severity} | {n} | " + " | ".join(text(cell.get(m, [])) for m in metrics) + " |"
        )
        for m in metrics:
            d = describe(cell.get(m, []))
            csv_rows.append([name, severity, m, d["n"], d["mean"], d["std"], d["ci_lo"], d["ci_hi"]])
    markdown = "\n".join(lines) + "\n"
    out.mkdir(parents=True, exist_ok=True)
    atomic_write(out / "corruption_table.md", lambda f: f.write(markdown.encode()))
    header = ["corruption", "severity", "metric", "n", "mean", "std", "ci_lo", "ci_hi"]
    write_csv(out / "corruption_table.csv", header, csv_rows)
    return markdown


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("folders", nargs="+", help="folders holding evaluation.json files (searched below)")
    parser.add_argument("--out", type=Path, default=None, help="where the table goes (default: first folder)")
    args = parser.parse_args(argv)
    try:
        rows = table(args.folders)
    except InputError as err:
        sys.exit(f"error: {err}")
    print(write(rows, args.out or Path(args.folders[0])), end="")


if __name__ == "__main__":
    main()

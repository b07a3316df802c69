"""The statistics of `compare` on planted sweeps of the named sweeps' shapes: CPU seconds per stage.

    python benchmarks/bench_compare.py                 # paper (2 x 10) and keep_prob_grid (30 x 3) shapes
    python benchmarks/bench_compare.py --report        # also write the report folder (figures, HTML)

Jobs are planted records (every default metric drawn at random, no predictions), so the numbers are the
statistics alone: loading, summaries, unpaired and paired tests, verdicts. CPU time (process time) is
printed beside wall time, as the first is less sensitive to a busy machine. Asserts nothing.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.table import Table

from bayesdrive.analysis.compare import compare
from bayesdrive.metrics.registry import COMPARE

SHAPES = {
    "paper": ({"dropout": ["spatial", "element"]}, 10),
    "keep_prob_grid": (
        {
            "dropout": ["spatial", "element"],
            "dropout.keep_prob.conv": ["0.5", "0.7", "0.8", "0.9", "0.95"],
            "dropout.keep_prob.fc": ["0.5", "0.7", "0.9"],
        },
        3,
    ),
}


def plant(root: Path, factors: dict[str, list[str]], seeds: int, rng: np.random.Generator) -> int:
    grid = [{}]
    for key, values in factors.items():
        grid = [g | {key: v} for g in grid for v in values]
    num = 0
    for seed in range(seeds):
        for setting in grid:
            folder = root / str(num)
            (folder / ".hydra").mkdir(parents=True)
            overrides = [f"{k}={v}" for k, v in setting.items()] + [f"seed={seed}"]
            (folder / ".hydra" / "overrides.yaml").write_text(json.dumps(overrides))
            (folder / ".hydra" / "config.yaml").write_text(json.dumps({"task_name": "train", "seed": seed}))
            record: dict = {"status": "completed", "seed": seed, "config_hash": "planted"}
            for metric in COMPARE:
                *path, key = metric.split("/")
                node = record
                for part in path:
                    node = node.setdefault(part, {})
                node[key] = float(rng.normal(1.0, 0.1))
            (folder / "metrics.json").write_text(json.dumps(record))
            num += 1
    return num


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--report", action="store_true", help="also time write_report")
    args = ap.parse_args()
    table = Table(title="compare on planted sweeps")
    for col in ("sweep", "jobs", "groups", "tests", "verdicts", "CPU s", "wall s"):
        table.add_column(col, justify="right")
    for name, (factors, seeds) in SHAPES.items():
        with tempfile.TemporaryDirectory() as tmp:
            jobs = plant(Path(tmp), factors, seeds, np.random.default_rng(0))
            cpu, wall = time.process_time(), time.perf_counter()
            comp = compare([tmp])
            if args.report:
                from bayesdrive.analysis.report import write_report

                write_report(comp, Path(tmp) / "report")
            cpu, wall = time.process_time() - cpu, time.perf_counter() - wall
        table.add_row(
            name, str(jobs), str(len(comp.groups)), str(len(comp.tests)), str(len(comp.verdicts)),
            f"{cpu:.2f}", f"{wall:.2f}",
        )  # fmt: skip
    Console().print(table)


if __name__ == "__main__":
    main()

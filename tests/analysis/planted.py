"""Planted sweep folders: job dirs with the files a real sweep writes, metrics drawn with known answers."""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import yaml


def write_job(
    folder: Path, overrides: Sequence[str], status: str = "completed", seed: int = 0, **sections: Any
) -> Path:
    (folder / ".hydra").mkdir(parents=True, exist_ok=True)
    (folder / ".hydra" / "overrides.yaml").write_text(yaml.safe_dump(list(overrides)))
    (folder / ".hydra" / "config.yaml").write_text(yaml.safe_dump({"task_name": "train", "seed": seed}))
    record = {"status": status, "seed": seed, "config_hash": "planted", "version": "0"} | sections
    (folder / "metrics.json").write_text(json.dumps(record))
    return folder


def plant_sweep(root: Path, groups: dict[str, dict[str, Sequence[float]]]) -> Path:
    """groups: dropout kind -> {"section/metric": one value per seed}; jobs numbered like Hydra's."""
    num = 0
    for kind, metrics in groups.items():
        n = len(next(iter(metrics.values())))
        for seed in range(n):
            sections: dict[str, dict[str, float]] = {}
            for name, values in metrics.items():
                section, key = name.split("/")
                sections.setdefault(section, {})[key] = float(values[seed])
            write_job(
                root / str(num), [f"dropout={kind}", f"seed={seed}", "+sweep=paper"], seed=seed, **sections
            )
            num += 1
    return root
